//! A sparse LU refactorised numerically on a fixed pivot sequence (KLU's `refactor`).
//!
//! The Newton matrices of consecutive steps share their pattern and change by O(Δt), so the
//! row pivots that partial pivoting chose for one of them serve the next ones. With the pivot
//! sequence and the patterns of L and U fixed, the left-looking elimination PAQ = LU (Gilbert &
//! Peierls) has no search left in it: it is compiled once into a list of updates
//! F\[t\] −= F\[l\] · F\[u\] on one flat array F of the factors' entries, and a refactorisation
//! runs that list. A pivot that has become small against its column (a multiplier above
//! [`GROWTH_LIMIT`]) makes [`StaticLu::refactor`] fail, and the caller pivots afresh.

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

    fn push_column(&mut self, rows: impl Iterator<Item = Ix>) {
        if self.ptr.is_empty() {
            self.ptr.push(0);
        }
        self.rows.extend(rows);
        self.ptr.push(self.rows.len() as Ix);
    }
}

/// The entries of one column of faer's factors: (pivot row, value) of U above the diagonal,
/// U's diagonal, and L below it.
type Column = (Vec<(Ix, f64)>, f64, Vec<(Ix, f64)>);

fn faer_column(
    lu: &faer::sparse::linalg::lu::simplicial::SimplicialLu<Ix, f64>,
    j: usize,
) -> Column {
    let (l, u) = (lu.l_factor_unsorted(), lu.u_factor_unsorted());
    let mut diagonal = 0.0;
    let mut upper: Vec<(Ix, f64)> = u
        .row_idx_of_col_raw(j)
        .iter()
        .zip(u.val_of_col(j))
        .filter_map(|(&i, &v)| {
            if i as usize == j {
                diagonal = v;
                None
            } else {
                Some((i, v))
            }
        })
        .collect();
    upper.sort_unstable_by_key(|e| e.0);
    let lower = l
        .row_idx_of_col_raw(j)
        .iter()
        .zip(l.val_of_col(j))
        .filter(|e| *e.0 as usize != j)
        .map(|(&i, &v)| (i, v))
        .collect();
    (upper, diagonal, lower)
}

impl StaticLu {
    /// Compiles the refactorisation from a factorisation by faer's simplicial LU with partial
    /// pivoting of A (`row_position[i]`: pivot position of row i; `col_perm[j]`: the column of
    /// A eliminated j-th; `col_ptr`, `row_idx`: A's pattern). `None` if the factors' pattern
    /// does not hold the elimination's updates (it always does for faer's symbolic reach).
    pub fn from_faer(
        lu: &faer::sparse::linalg::lu::simplicial::SimplicialLu<Ix, f64>,
        row_position: &[Ix],
        col_perm: &[Ix],
        (col_ptr, row_idx): (&[Ix], &[Ix]),
    ) -> Option<Self> {
        let n = col_perm.len();
        let (mut upper, mut lower) = (Pattern::default(), Pattern::default());
        let (mut upper_values, mut diagonal, mut lower_values) =
            (Vec::new(), Vec::with_capacity(n), Vec::new());
        for j in 0..n {
            let (u, d, l) = faer_column(lu, j);
            upper.push_column(u.iter().map(|e| e.0));
            upper_values.extend(u.iter().map(|e| e.1));
            diagonal.push(d);
            lower.push_column(l.iter().map(|e| e.0));
            lower_values.extend(l.iter().map(|e| e.1));
        }
        let mut lu = Self {
            row_position: row_position.to_vec(),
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
            && self.upper.ptr.len() == n + 1
            && self.lower.ptr.len() == n + 1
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
        f.fill(0.0);
        for (&t, &v) in self.a_target.iter().zip(a_values) {
            f[t as usize] += v;
        }
        let mut op = 0;
        for j in 0..self.col_perm.len() {
            for p in self.upper.range(j) {
                let (u, end) = (f[p], self.ops_end[p] as usize);
                if u != 0.0 {
                    let source = self.sources[p] as usize;
                    for (i, &t) in self.ops[op..end].iter().enumerate() {
                        // SAFETY: every target and source is below values.len()
                        // (indices_valid, checked when the factors were compiled).
                        unsafe {
                            let x = *f.get_unchecked(source + i);
                            *f.get_unchecked_mut(t as usize) -= x * u;
                        }
                    }
                }
                op = end;
            }
            let pivot = f[self.diagonal(j)];
            if pivot == 0.0 || !pivot.is_finite() {
                return false;
            }
            // The column scaled and its largest entry found in one pass.
            let inverse = 1.0 / pivot;
            let mut largest = 0.0_f64;
            for x in &mut f[self.below(j)] {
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
        for k in 0..y.len() {
            let yk = y[k];
            if yk != 0.0 {
                let rows = &self.lower.rows[self.lower.range(k)];
                for (&i, &l) in rows.iter().zip(&f[self.below(k)]) {
                    // SAFETY: every row is below n = y.len() (indices_valid).
                    unsafe { *y.get_unchecked_mut(i as usize) -= l * yk };
                }
            }
        }
        for j in (0..y.len()).rev() {
            let yj = y[j] / f[self.diagonal(j)];
            y[j] = yj;
            if yj != 0.0 {
                let above = self.upper.range(j);
                for (&i, &u) in self.upper.rows[above.clone()].iter().zip(&f[above]) {
                    // SAFETY: as above.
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
