//! A sparse LU refactorised numerically on a fixed pivot sequence (KLU's `refactor`).
//!
//! The Newton matrices of consecutive steps share their pattern and change by O(Δt), so the
//! row pivots that partial pivoting chose for one of them serve the next ones. With the pivot
//! sequence and the patterns of L and U fixed, the left-looking elimination PAQ = LU (Gilbert &
//! Peierls) has no search left in it: it is compiled once into a list of updates
//! F\[t\] −= F\[l\] · F\[u\] on one flat array F of the factors' entries, and a refactorisation
//! runs that list. A pivot that has become small against its column (a multiplier above
//! [`GROWTH_LIMIT`]) makes [`StaticLu::refactor`] fail, and the caller pivots afresh
//! ([`StaticLu::pivoting`]: the same elimination with a pivot search, writing the factors in
//! the refactorisation's layout; faer's simplicial LU and a copy of its factors into that
//! layout took a quarter more instructions on the chain N = 30).

/// Index type of the factors (32 bits: the factors are streamed at every solve).
pub type Ix = u32;

/// The largest multiplier |L_ij| a refactorisation accepts (partial pivoting keeps them ≤ 1).
pub const GROWTH_LIMIT: f64 = 10.0;

/// PAQ = LU with L unit lower triangular and U upper triangular, in pivot order, in one array
/// laid out as [U above the diagonal, by columns | the diagonal | L below it, by columns], so
/// that each triangular solve streams its own factor only (on the chain N = 1000 the factors
/// outgrow the caches) and a refactorisation writes where the solves read.
#[derive(Debug, Clone)]
pub struct StaticLu {
    /// Pivot position of each row of A.
    row_position: Vec<Ix>,
    /// The column of A at each pivot position.
    col_perm: Vec<Ix>,
    /// U's pattern above the diagonal (rows ascending in every column: the elimination
    /// order), its entries at the start of `values`.
    upper: Pattern,
    /// L's pattern below the diagonal, its entries after the diagonal in `values`.
    lower: Pattern,
    values: Vec<f64>,
    /// Where each entry of A (in its compressed-column order) goes in `values`.
    a_target: Vec<Ix>,
    /// The targets of the updates by each entry of U, in elimination order; those of U's
    /// p-th entry (row k) end at `ops_end[p]`, and their sources are L's column k in order,
    /// from `sources[p]` on (one index per update: the sources are consecutive).
    ops: Vec<Ix>,
    ops_end: Vec<Ix>,
    sources: Vec<Ix>,
    /// Dense work vector of the solves, zero between uses.
    work: Vec<f64>,
}

/// The rows of one triangular factor by columns (without the diagonal).
#[derive(Debug, Clone, Default)]
struct Pattern {
    ptr: Vec<Ix>,
    rows: Vec<Ix>,
}

impl Pattern {
    fn range(&self, j: usize) -> std::ops::Range<usize> {
        self.ptr[j] as usize..self.ptr[j + 1] as usize
    }

    /// [`Pattern::range`] without checks.
    ///
    /// # Safety
    /// j < the number of columns of a pattern that is [`Pattern::valid`].
    unsafe fn range_unchecked(&self, j: usize) -> std::ops::Range<usize> {
        unsafe { *self.ptr.get_unchecked(j) as usize..*self.ptr.get_unchecked(j + 1) as usize }
    }

    /// Whether the pattern has `n` columns whose ranges ascend from 0 to its rows' count.
    fn valid(&self, n: usize) -> bool {
        self.ptr.len() == n + 1
            && self.ptr[0] == 0
            && self.ptr.windows(2).all(|w| w[0] <= w[1])
            && self.ptr[n] as usize == self.rows.len()
    }

    fn push_column(&mut self, rows: impl Iterator<Item = Ix>) {
        if self.ptr.is_empty() {
            self.ptr.push(0);
        }
        self.rows.extend(rows);
        self.ptr.push(self.rows.len() as Ix);
    }
}

/// The columns of L and U as the pivoting factorisation finds them: L's rows still the rows
/// of A (their pivot positions are known only at the end).
#[derive(Default)]
struct Columns {
    upper: Pattern,
    upper_values: Vec<f64>,
    diagonal: Vec<f64>,
    lower: Pattern,
    lower_values: Vec<f64>,
}

/// The state of the pivoting factorisation: each row's pivot position (`Ix::MAX` while it has
/// none) and each position's row, and the work of one column: the dense column x (zero
/// outside `touched`), which rows it touches, and the pivot positions still to eliminate.
struct ColumnWork {
    position: Vec<Ix>,
    pivot_row: Vec<Ix>,
    x: Vec<f64>,
    marked: Vec<bool>,
    touched: Vec<Ix>,
    pending: std::collections::BinaryHeap<std::cmp::Reverse<Ix>>,
}

impl ColumnWork {
    /// Marks row r of the column as structurally non-zero; a pivoted row's position is queued
    /// for elimination.
    fn mark(&mut self, r: Ix) {
        if !self.marked[r as usize] {
            self.marked[r as usize] = true;
            self.touched.push(r);
            if self.position[r as usize] != Ix::MAX {
                self.pending
                    .push(std::cmp::Reverse(self.position[r as usize]));
            }
        }
    }
}

impl Columns {
    /// Column j of L and U (Gilbert & Peierls): x = A's column `a` less L's columns k times
    /// U_kj in ascending k (a row of L's column k is pivoted only after k, so ascending order
    /// is an order of the triangular solve, and it is [`StaticLu::refactor`]'s: the values
    /// come out as a refactorisation on these pivots computes them), then the largest entry
    /// of the rows not yet pivoted as the pivot. `false` if there is none or it is zero.
    fn eliminate(&mut self, (a_rows, a_values): (&[Ix], &[f64]), w: &mut ColumnWork) -> bool {
        for (&r, &v) in a_rows.iter().zip(a_values) {
            w.mark(r);
            w.x[r as usize] += v;
        }
        let mut rows = Vec::new();
        while let Some(std::cmp::Reverse(k)) = w.pending.pop() {
            let u = w.x[w.pivot_row[k as usize] as usize];
            rows.push(k);
            self.upper_values.push(u);
            let range = self.lower.range(k as usize);
            for (&i, &l) in self.lower.rows[range.clone()]
                .iter()
                .zip(&self.lower_values[range])
            {
                w.mark(i);
                if u != 0.0 {
                    w.x[i as usize] -= l * u;
                }
            }
        }
        self.upper.push_column(rows.into_iter());
        let candidates = w
            .touched
            .iter()
            .filter(|&&r| w.position[r as usize] == Ix::MAX);
        let best = candidates.fold(None, |best: Option<Ix>, &r| match best {
            Some(b) if w.x[r as usize].abs() <= w.x[b as usize].abs() => Some(b),
            _ => Some(r),
        });
        let pivot = best.map_or(0.0, |r| w.x[r as usize]);
        let found = pivot != 0.0 && pivot.is_finite();
        if let (Some(r), true) = (best, found) {
            let j = self.diagonal.len() as Ix;
            (w.position[r as usize], w.pivot_row[j as usize]) = (j, r);
            self.diagonal.push(pivot);
            let inverse = 1.0 / pivot;
            let below = w
                .touched
                .iter()
                .filter(|&&i| w.position[i as usize] == Ix::MAX);
            let start = self.lower.rows.len();
            self.lower.push_column(below.copied());
            let lower = &self.lower.rows[start..];
            self.lower_values
                .extend(lower.iter().map(|&i| w.x[i as usize] * inverse));
        }
        for &r in &w.touched {
            (w.x[r as usize], w.marked[r as usize]) = (0.0, false);
        }
        w.touched.clear();
        found
    }
}

impl StaticLu {
    /// Factorises A (`col_ptr`, `row_idx`, `values`: compressed columns) with partial pivoting
    /// in the column order `col_perm` (`col_perm[j]`: the column of A eliminated j-th), and
    /// compiles the refactorisation on its pivots; `None` if A is singular (no non-zero pivot
    /// left in a column).
    pub fn pivoting(
        col_perm: &[Ix],
        (col_ptr, row_idx): (&[Ix], &[Ix]),
        values: &[f64],
    ) -> Option<Self> {
        let n = col_perm.len();
        let mut columns = Columns::default();
        let mut work = ColumnWork {
            position: vec![Ix::MAX; n],
            pivot_row: vec![Ix::MAX; n],
            x: vec![0.0; n],
            marked: vec![false; n],
            touched: Vec::new(),
            pending: std::collections::BinaryHeap::new(),
        };
        for &a in col_perm {
            let entries = col_ptr[a as usize] as usize..col_ptr[a as usize + 1] as usize;
            let column = (&row_idx[entries.clone()], &values[entries]);
            columns.eliminate(column, &mut work).then_some(())?;
        }
        let position = work.position;
        // L's rows from rows of A to their pivot positions.
        for r in &mut columns.lower.rows {
            *r = position[*r as usize];
        }
        let Columns {
            upper,
            upper_values,
            diagonal,
            lower,
            lower_values,
        } = columns;
        let mut lu = Self {
            row_position: position,
            col_perm: col_perm.to_vec(),
            upper,
            lower,
            values: [upper_values, diagonal, lower_values].concat(),
            a_target: Vec::new(),
            ops: Vec::new(),
            ops_end: Vec::new(),
            sources: Vec::new(),
            work: vec![0.0; n],
        };
        lu.compile(col_ptr, row_idx)?;
        lu.indices_valid().then_some(lu)
    }

    /// Where U_jj is in `values`.
    fn diagonal(&self, j: usize) -> usize {
        self.upper.rows.len() + j
    }

    /// Where column j's entries of L are in `values`.
    fn below(&self, j: usize) -> std::ops::Range<usize> {
        let offset = self.upper.rows.len() + self.col_perm.len();
        let range = self.lower.range(j);
        offset + range.start..offset + range.end
    }

    /// Column j's entries in `values` with their pivot rows.
    fn entries(&self, j: usize) -> impl Iterator<Item = (usize, Ix)> + '_ {
        let upper = self.upper.range(j).map(|p| (p, self.upper.rows[p]));
        let lower = self
            .below(j)
            .zip(self.lower.range(j))
            .map(|(p, q)| (p, self.lower.rows[q]));
        upper
            .chain(std::iter::once((self.diagonal(j), j as Ix)))
            .chain(lower)
    }

    /// The scatter of A into the factors' storage and the list of updates.
    fn compile(&mut self, col_ptr: &[Ix], row_idx: &[Ix]) -> Option<()> {
        let n = self.col_perm.len();
        // Position of each pivot row in the column being compiled.
        let mut position = vec![Ix::MAX; n];
        self.a_target = vec![0; row_idx.len()];
        self.ops_end = vec![0; self.upper.rows.len()];
        self.sources = vec![0; self.upper.rows.len()];
        for j in 0..n {
            for (p, row) in self.entries(j) {
                position[row as usize] = p as Ix;
            }
            let a = self.col_perm[j] as usize;
            for k in col_ptr[a] as usize..col_ptr[a + 1] as usize {
                let target = position[self.row_position[row_idx[k] as usize] as usize];
                (target != Ix::MAX).then_some(())?;
                self.a_target[k] = target;
            }
            for p in self.upper.range(j) {
                let k = self.upper.rows[p] as usize;
                self.sources[p] = self.below(k).start as Ix;
                for r in self.lower.range(k) {
                    let target = position[self.lower.rows[r] as usize];
                    (target != Ix::MAX).then_some(())?;
                    self.ops.push(target);
                }
                self.ops_end[p] = self.ops.len() as Ix;
            }
            for (_, row) in self.entries(j) {
                position[row as usize] = Ix::MAX;
            }
        }
        Some(())
    }

    /// Whether every stored index is in range (checked once, so that the loops of
    /// [`StaticLu::refactor`] and [`StaticLu::solve_in_place`] index without checks).
    fn indices_valid(&self) -> bool {
        let (n, len) = (self.col_perm.len(), self.values.len());
        let within = |v: &[Ix], bound: usize| v.iter().all(|&i| (i as usize) < bound);
        self.work.len() == n
            && self.row_position.len() == n
            && self.upper.valid(n)
            && self.lower.valid(n)
            && len == self.upper.rows.len() + n + self.lower.rows.len()
            && within(&self.upper.rows, n)
            && within(&self.lower.rows, n)
            && within(&self.row_position, n)
            && within(&self.col_perm, n)
            && within(&self.a_target, len)
            && within(&self.ops, len)
            && self.sources_valid(len)
    }

    /// Whether every update's source, `sources[p]` plus its place among U's p-th entry's
    /// updates, is below `len`, and the updates' ends ascend to their count.
    fn sources_valid(&self, len: usize) -> bool {
        let mut op = 0;
        let valid = self
            .ops_end
            .iter()
            .zip(&self.sources)
            .all(|(&end, &source)| {
                let (end, count) = (end as usize, (end as usize).wrapping_sub(op));
                op = end;
                end <= self.ops.len() && count <= len && (source as usize) <= len - count
            });
        valid
            && self.ops_end.len() == self.upper.rows.len()
            && self.sources.len() == self.ops_end.len()
    }

    /// Refactorises A, given by its values in the compressed-column order of the pattern the
    /// pivots were chosen on, on the fixed pivot sequence; `false` if a pivot is zero, not
    /// finite or smaller than 1/[`GROWTH_LIMIT`] of an entry below it (the factors are then
    /// invalid until a refactorisation succeeds).
    pub fn refactor(&mut self, a_values: &[f64]) -> bool {
        let mut f = std::mem::take(&mut self.values);
        let ok = self.eliminate(&mut f, a_values);
        self.values = f;
        ok
    }

    /// The refactorisation into `f` (the factors' entries, taken out of `self`).
    fn eliminate(&self, f: &mut [f64], a_values: &[f64]) -> bool {
        let n = self.col_perm.len();
        assert_eq!(f.len(), self.upper.rows.len() + n + self.lower.rows.len());
        f.fill(0.0);
        for (&t, &v) in self.a_target.iter().zip(a_values) {
            f[t as usize] += v;
        }
        let mut op = 0;
        for j in 0..n {
            // SAFETY (this loop): j < n, the patterns are valid, every entry p of U is below
            // ops_end.len() = sources.len(), the updates' ends ascend to ops.len(), and every
            // target and source is below values.len() = f.len() (indices_valid, checked when
            // the factors were compiled).
            for p in unsafe { self.upper.range_unchecked(j) } {
                let (u, end) = unsafe { (*f.get_unchecked(p), *self.ops_end.get_unchecked(p)) };
                let end = end as usize;
                if u != 0.0 {
                    let source = unsafe { *self.sources.get_unchecked(p) } as usize;
                    for (i, &t) in unsafe { self.ops.get_unchecked(op..end) }
                        .iter()
                        .enumerate()
                    {
                        unsafe {
                            let x = *f.get_unchecked(source + i);
                            *f.get_unchecked_mut(t as usize) -= x * u;
                        }
                    }
                }
                op = end;
            }
            let pivot = unsafe { *f.get_unchecked(self.diagonal(j)) };
            if pivot == 0.0 || !pivot.is_finite() {
                return false;
            }
            // The column scaled and its largest entry found in one pass.
            let inverse = 1.0 / pivot;
            let mut largest = 0.0_f64;
            let below = unsafe { self.lower.range_unchecked(j) };
            let offset = self.upper.rows.len() + n;
            for x in unsafe { f.get_unchecked_mut(offset + below.start..offset + below.end) } {
                largest = largest.max(x.abs());
                *x *= inverse;
            }
            if largest > GROWTH_LIMIT * pivot.abs() {
                return false;
            }
        }
        true
    }

    /// Overwrites b with A⁻¹ b (b has the matrix's dimension).
    pub fn solve_in_place(&mut self, b: &mut [f64]) {
        assert_eq!(b.len(), self.work.len());
        // Taken out for the solve so that the factors' accessors may borrow `self`.
        let mut y = std::mem::take(&mut self.work);
        for (&p, &v) in self.row_position.iter().zip(b.iter()) {
            y[p as usize] = v;
        }
        let f = &self.values;
        let n = y.len();
        let offset = self.upper.rows.len() + n;
        // SAFETY (both loops): k, j < n = y.len(), the patterns are valid, their entries are
        // below values.len() in the layout of `values`, and every row is below n
        // (indices_valid).
        for k in 0..n {
            let yk = unsafe { *y.get_unchecked(k) };
            if yk != 0.0 {
                let below = unsafe { self.lower.range_unchecked(k) };
                let rows = unsafe { self.lower.rows.get_unchecked(below.clone()) };
                let l = unsafe { f.get_unchecked(offset + below.start..offset + below.end) };
                for (&i, &l) in rows.iter().zip(l) {
                    unsafe { *y.get_unchecked_mut(i as usize) -= l * yk };
                }
            }
        }
        for j in (0..n).rev() {
            let yj = unsafe { *y.get_unchecked(j) / *f.get_unchecked(self.diagonal(j)) };
            unsafe { *y.get_unchecked_mut(j) = yj };
            if yj != 0.0 {
                let above = unsafe { self.upper.range_unchecked(j) };
                let rows = unsafe { self.upper.rows.get_unchecked(above.clone()) };
                for (&i, &u) in rows.iter().zip(unsafe { f.get_unchecked(above) }) {
                    unsafe { *y.get_unchecked_mut(i as usize) -= u * yj };
                }
            }
        }
        for (j, &c) in self.col_perm.iter().enumerate() {
            b[c as usize] = std::mem::take(&mut y[j]);
        }
        self.work = y;
    }
}
