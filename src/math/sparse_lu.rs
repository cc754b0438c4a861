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

/// PAQ = LU with L unit lower triangular and U upper triangular, in pivot order, stored by
/// columns in one array: column j holds U's entries above the diagonal (rows ascending, the
/// elimination order), then U_jj, then L's entries below the diagonal.
#[derive(Debug, Clone)]
pub struct StaticLu {
    /// Pivot position of each row of A.
    row_position: Vec<Ix>,
    /// The column of A at each pivot position.
    col_perm: Vec<Ix>,
    /// Where each column starts in `values` (n + 1 entries).
    col_start: Vec<Ix>,
    /// Where each column's diagonal entry is.
    diagonal: Vec<Ix>,
    /// The pivot row of each entry.
    rows: Vec<Ix>,
    values: Vec<f64>,
    /// Where each entry of A (in its compressed-column order) goes in `values`.
    a_target: Vec<Ix>,
    /// The updates (target, entry of L) by each entry of U, in elimination order; the
    /// updates of the U entry at position p end at `ops_end[p]`.
    ops: Vec<(Ix, Ix)>,
    ops_end: Vec<Ix>,
    /// L below and U above the diagonal, copied out of `values` after every factorisation
    /// so that each triangular solve streams its own factor only (on the chain N = 1000 the
    /// factors outgrow the caches).
    lower: Triangle,
    upper: Triangle,
    pivots: Vec<f64>,
    /// Dense work vector of the solves, zero between uses.
    work: Vec<f64>,
}

/// The entries of one triangular factor by columns (without the diagonal).
#[derive(Debug, Clone, Default)]
struct Triangle {
    ptr: Vec<Ix>,
    rows: Vec<Ix>,
    values: Vec<f64>,
}

impl Triangle {
    /// Column j's (rows, values).
    fn column(&self, j: usize) -> (&[Ix], &[f64]) {
        let range = self.ptr[j] as usize..self.ptr[j + 1] as usize;
        (&self.rows[range.clone()], &self.values[range])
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
        let (mut col_start, mut diagonal) = (vec![0 as Ix], Vec::with_capacity(n));
        let (mut rows, mut values) = (Vec::new(), Vec::new());
        for j in 0..n {
            let (upper, d, lower) = faer_column(lu, j);
            for (i, v) in upper {
                rows.push(i);
                values.push(v);
            }
            diagonal.push(rows.len() as Ix);
            rows.push(j as Ix);
            values.push(d);
            for (i, v) in lower {
                rows.push(i);
                values.push(v);
            }
            col_start.push(rows.len() as Ix);
        }
        let mut lu = Self {
            row_position: row_position.to_vec(),
            col_perm: col_perm.to_vec(),
            col_start,
            diagonal,
            rows,
            values,
            a_target: Vec::new(),
            ops: Vec::new(),
            ops_end: Vec::new(),
            lower: Triangle::default(),
            upper: Triangle::default(),
            pivots: vec![0.0; n],
            work: vec![0.0; n],
        };
        lu.compile(col_ptr, row_idx)?;
        lu.split();
        lu.indices_valid().then_some(lu)
    }

    fn column(&self, j: usize) -> std::ops::Range<usize> {
        self.col_start[j] as usize..self.col_start[j + 1] as usize
    }

    /// The scatter of A into the factors' storage and the list of updates.
    fn compile(&mut self, col_ptr: &[Ix], row_idx: &[Ix]) -> Option<()> {
        let n = self.col_perm.len();
        // Position of each pivot row in the column being compiled.
        let mut position = vec![Ix::MAX; n];
        self.a_target = vec![0; row_idx.len()];
        self.ops_end = vec![0; self.rows.len()];
        for j in 0..n {
            for p in self.column(j) {
                position[self.rows[p] as usize] = p as Ix;
            }
            let a = self.col_perm[j] as usize;
            for k in col_ptr[a] as usize..col_ptr[a + 1] as usize {
                let target = position[self.row_position[row_idx[k] as usize] as usize];
                (target != Ix::MAX).then_some(())?;
                self.a_target[k] = target;
            }
            for p in self.col_start[j] as usize..self.diagonal[j] as usize {
                let k = self.rows[p] as usize;
                for q in self.diagonal[k] as usize + 1..self.col_start[k + 1] as usize {
                    let target = position[self.rows[q] as usize];
                    (target != Ix::MAX).then_some(())?;
                    self.ops.push((target, q as Ix));
                }
                self.ops_end[p] = self.ops.len() as Ix;
            }
            for p in self.column(j) {
                position[self.rows[p] as usize] = Ix::MAX;
            }
        }
        Some(())
    }

    /// Copies L, U and the pivots out of `values` (their patterns on the first call).
    fn split(&mut self) {
        let n = self.col_perm.len();
        if self.lower.ptr.is_empty() {
            for j in 0..n {
                let (d, end) = (self.diagonal[j] as usize, self.col_start[j + 1] as usize);
                self.upper.ptr.push(self.upper.rows.len() as Ix);
                self.upper
                    .rows
                    .extend(&self.rows[self.col_start[j] as usize..d]);
                self.lower.ptr.push(self.lower.rows.len() as Ix);
                self.lower.rows.extend(&self.rows[d + 1..end]);
            }
            self.upper.ptr.push(self.upper.rows.len() as Ix);
            self.lower.ptr.push(self.lower.rows.len() as Ix);
        }
        self.upper.values.clear();
        self.lower.values.clear();
        for j in 0..n {
            let (d, end) = (self.diagonal[j] as usize, self.col_start[j + 1] as usize);
            self.upper
                .values
                .extend(&self.values[self.col_start[j] as usize..d]);
            self.pivots[j] = self.values[d];
            self.lower.values.extend(&self.values[d + 1..end]);
        }
    }

    /// Entries of L and U (with the diagonal).
    pub fn factor_entries(&self) -> usize {
        self.rows.len() - self.col_perm.len()
    }

    /// Whether every stored index is in range (checked once, so that the loops of
    /// [`StaticLu::refactor`] and [`StaticLu::solve_in_place`] index without checks).
    fn indices_valid(&self) -> bool {
        let (n, len) = (self.col_perm.len(), self.values.len());
        let within = |v: &[Ix], bound: usize| v.iter().all(|&i| (i as usize) < bound);
        let monotone = self.col_start.windows(2).all(|w| w[0] <= w[1]);
        let diagonals = (0..n).all(|j| {
            let d = self.diagonal[j];
            self.col_start[j] <= d && d < self.col_start[j + 1]
        });
        let ops_ordered = self.ops_end.windows(2).all(|w| w[0] <= w[1] || w[1] == 0);
        self.col_start.len() == n + 1
            && self.col_start[n] as usize == len
            && self.work.len() == n
            && self.row_position.len() == n
            && monotone
            && diagonals
            && ops_ordered
            && within(&self.rows, n)
            && within(&self.row_position, n)
            && within(&self.col_perm, n)
            && within(&self.a_target, len)
            && within(&self.ops_end, self.ops.len() + 1)
            && self
                .ops
                .iter()
                .all(|&(t, l)| (t as usize) < len && (l as usize) < len)
    }

    /// Refactorises A, given by its values in the compressed-column order of the pattern the
    /// pivots were chosen on, on the fixed pivot sequence; `false` if a pivot is zero, not
    /// finite or smaller than 1/[`GROWTH_LIMIT`] of an entry below it (the factors are then
    /// invalid until a refactorisation succeeds).
    pub fn refactor(&mut self, a_values: &[f64]) -> bool {
        let f = &mut self.values;
        f.fill(0.0);
        for (&t, &v) in self.a_target.iter().zip(a_values) {
            f[t as usize] += v;
        }
        let mut op = 0;
        for j in 0..self.col_perm.len() {
            let d = self.diagonal[j] as usize;
            for p in self.col_start[j] as usize..d {
                let (u, end) = (f[p], self.ops_end[p] as usize);
                if u != 0.0 {
                    for &(t, l) in &self.ops[op..end] {
                        // SAFETY: every target and source is below values.len()
                        // (indices_valid, checked when the factors were compiled).
                        unsafe {
                            let x = *f.get_unchecked(l as usize);
                            *f.get_unchecked_mut(t as usize) -= x * u;
                        }
                    }
                }
                op = end;
            }
            let (pivot, below) = (f[d], d + 1..self.col_start[j + 1] as usize);
            let largest = f[below.clone()].iter().fold(0.0_f64, |m, x| m.max(x.abs()));
            if pivot == 0.0 || !pivot.is_finite() || largest > GROWTH_LIMIT * pivot.abs() {
                return false;
            }
            let inverse = 1.0 / pivot;
            f[below].iter_mut().for_each(|x| *x *= inverse);
        }
        self.split();
        true
    }

    /// Overwrites b with A⁻¹ b (b has the matrix's dimension).
    pub fn solve_in_place(&mut self, b: &mut [f64]) {
        assert_eq!(b.len(), self.work.len());
        let y = &mut self.work;
        for (&p, &v) in self.row_position.iter().zip(b.iter()) {
            y[p as usize] = v;
        }
        for k in 0..y.len() {
            let yk = y[k];
            if yk != 0.0 {
                let (rows, values) = self.lower.column(k);
                for (&i, &l) in rows.iter().zip(values) {
                    // SAFETY: every row is below n = y.len() (indices_valid).
                    unsafe { *y.get_unchecked_mut(i as usize) -= l * yk };
                }
            }
        }
        for j in (0..y.len()).rev() {
            let yj = y[j] / self.pivots[j];
            y[j] = yj;
            if yj != 0.0 {
                let (rows, values) = self.upper.column(j);
                for (&i, &u) in rows.iter().zip(values) {
                    // SAFETY: as above.
                    unsafe { *y.get_unchecked_mut(i as usize) -= u * yj };
                }
            }
        }
        for (j, &c) in self.col_perm.iter().enumerate() {
            b[c as usize] = std::mem::take(&mut y[j]);
        }
    }
}
