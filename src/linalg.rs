//! The seam between assembly and linear algebra.
//!
//! Elements write matrix entries through [`Sink`] without knowing the storage; the Newton
//! iteration solves through [`LinearSolver`] without knowing the factorisation. Today the
//! storage is dense and the solver is faer's partial-pivoting LU; a sparse pattern and a
//! symbolic-once factorisation can replace them behind the same two traits.

use faer::Mat;
use faer::prelude::Solve;

/// Receives additive matrix entries `A[row, col] += value`.
pub trait Sink {
    /// A[row, col] += value.
    fn add(&mut self, row: usize, col: usize, value: f64);
}

/// Column-major dense matrix used for assembly.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseMatrix {
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// Entries, column by column.
    pub data: Vec<f64>,
}

impl DenseMatrix {
    /// The zero matrix of the given size.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    /// Sets every entry to zero, keeping the storage.
    pub fn clear(&mut self) {
        self.data.iter_mut().for_each(|x| *x = 0.0);
    }

    /// A[row, col].
    pub fn get(&self, row: usize, col: usize) -> f64 {
        self.data[col * self.rows + row]
    }

    /// `y = A x`.
    pub fn mul_vec(&self, x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; self.rows];
        for (c, &xc) in x.iter().enumerate() {
            if xc != 0.0 {
                let col = &self.data[c * self.rows..(c + 1) * self.rows];
                y.iter_mut().zip(col).for_each(|(yi, a)| *yi += a * xc);
            }
        }
        y
    }
}

impl Sink for DenseMatrix {
    fn add(&mut self, row: usize, col: usize, value: f64) {
        self.data[col * self.rows + row] += value;
    }
}

/// Adds into a sub-block of another sink, shifted by a row and column offset.
pub struct Offset<'a> {
    /// The sink written to.
    pub inner: &'a mut dyn Sink,
    /// Row offset.
    pub row: usize,
    /// Column offset.
    pub col: usize,
}

impl Sink for Offset<'_> {
    fn add(&mut self, row: usize, col: usize, value: f64) {
        self.inner.add(row + self.row, col + self.col, value);
    }
}

/// The linear solve of one Newton iteration: `A x = b`.
pub trait LinearSolver {
    /// Factorises `a` and solves `a x = b`; `None` when the matrix is numerically singular.
    fn solve(&mut self, a: &DenseMatrix, b: &[f64]) -> Option<Vec<f64>>;

    /// Factorises `a` once and solves for every column of `b`.
    fn solve_columns(&mut self, a: &DenseMatrix, b: &DenseMatrix) -> Option<DenseMatrix> {
        let mut out = DenseMatrix::zeros(b.rows, b.cols);
        for c in 0..b.cols {
            let x = self.solve(a, &b.data[c * b.rows..(c + 1) * b.rows])?;
            out.data[c * b.rows..(c + 1) * b.rows].copy_from_slice(&x);
        }
        Some(out)
    }
}

/// faer's dense LU with partial pivoting.
#[derive(Debug, Default)]
pub struct FaerDenseLu;

impl LinearSolver for FaerDenseLu {
    fn solve(&mut self, a: &DenseMatrix, b: &[f64]) -> Option<Vec<f64>> {
        let rhs = DenseMatrix {
            rows: b.len(),
            cols: 1,
            data: b.to_vec(),
        };
        self.solve_columns(a, &rhs).map(|x| x.data)
    }

    fn solve_columns(&mut self, a: &DenseMatrix, b: &DenseMatrix) -> Option<DenseMatrix> {
        let n = a.rows;
        let m = Mat::<f64>::from_fn(n, n, |i, j| a.get(i, j));
        let rhs = Mat::<f64>::from_fn(n, b.cols, |i, j| b.get(i, j));
        let lu = m.partial_piv_lu();
        let x = lu.solve(&rhs);
        let out = DenseMatrix {
            rows: n,
            cols: b.cols,
            data: (0..b.cols)
                .flat_map(|j| (0..n).map(move |i| (i, j)))
                .map(|(i, j)| x[(i, j)])
                .collect(),
        };
        // Partial pivoting does not report singularity; a zero pivot shows up as inf/NaN.
        out.data.iter().all(|v| v.is_finite()).then_some(out)
    }
}

/// Entries collected in assembly order, for a sparse matrix of fixed pattern.
#[derive(Debug, Clone, Default)]
pub struct Triplets {
    /// Row of each entry.
    pub rows: Vec<usize>,
    /// Column of each entry.
    pub cols: Vec<usize>,
    /// Value of each entry (duplicates are summed).
    pub vals: Vec<f64>,
}

impl Triplets {
    /// Forgets the entries, keeping the storage.
    pub fn clear(&mut self) {
        self.rows.clear();
        self.cols.clear();
        self.vals.clear();
    }
}

impl Sink for Triplets {
    fn add(&mut self, row: usize, col: usize, value: f64) {
        self.rows.push(row);
        self.cols.push(col);
        self.vals.push(value);
    }
}

/// Which factorisation the Newton iteration uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SolverKind {
    /// Dense below [`DENSE_LIMIT`] unknowns, sparse above.
    #[default]
    Auto,
    /// faer's dense partial-pivoting LU, full Newton steps.
    Dense,
    /// faer's sparse LU on a fixed pattern, factorisations reused as chord matrices.
    Sparse,
}

/// Up to this many unknowns `auto` uses the dense LU with full Newton steps; above, the sparse
/// LU whose factorisation is reused as a chord matrix across iterations and steps. From
/// `servodyn bench`: the sparse path wins from about 100 unknowns on (chain N = 10: 41 µs
/// against 116 µs per step); below, both take 10-25 µs per step, and full Newton keeps the
/// iteration count of small servo problems at 2-4.
pub const DENSE_LIMIT: usize = 60;

/// The Newton matrix of a step: assembled through a [`Sink`], factorised, solved.
pub trait NewtonMatrix {
    /// Assembles the matrix afresh with `fill` and factorises it; `false` if singular.
    fn factor(&mut self, fill: &mut dyn FnMut(&mut dyn Sink)) -> bool;
    /// Solves with the last factorisation.
    fn solve(&mut self, b: &[f64]) -> Option<Vec<f64>>;
    /// Whether a factorisation is worth keeping from one step to the next as a chord matrix
    /// (when factorising costs much more than evaluating a residual).
    fn reuse_across_steps(&self) -> bool {
        false
    }
}

/// A Newton matrix of `n` unknowns with the factorisation `kind`.
pub fn newton_matrix(n: usize, kind: SolverKind) -> Box<dyn NewtonMatrix> {
    let sparse = match kind {
        SolverKind::Auto => n > DENSE_LIMIT,
        SolverKind::Dense => false,
        SolverKind::Sparse => true,
    };
    if sparse {
        Box::new(SparseNewton::new(n))
    } else {
        Box::new(DenseNewton {
            matrix: DenseMatrix::zeros(n, n),
            lu: None,
        })
    }
}

/// Dense storage, faer's partial-pivoting LU.
pub struct DenseNewton {
    matrix: DenseMatrix,
    lu: Option<faer::linalg::solvers::PartialPivLu<f64>>,
}

impl NewtonMatrix for DenseNewton {
    fn factor(&mut self, fill: &mut dyn FnMut(&mut dyn Sink)) -> bool {
        self.matrix.clear();
        fill(&mut self.matrix);
        let n = self.matrix.rows;
        let a = faer::MatRef::from_column_major_slice(&self.matrix.data, n, n);
        self.lu = Some(a.partial_piv_lu());
        true
    }

    fn solve(&mut self, b: &[f64]) -> Option<Vec<f64>> {
        let lu = self.lu.as_ref()?;
        let rhs = faer::MatRef::from_column_major_slice(b, b.len(), 1);
        let x = lu.solve(rhs);
        let out: Vec<f64> = (0..b.len()).map(|i| x[(i, 0)]).collect();
        out.iter().all(|v| v.is_finite()).then_some(out)
    }
}

/// Sparse storage in one fixed pattern: the symbolic LU (column ordering, elimination tree)
/// is computed once from the first assembly, and every later assembly only refactors
/// numerically.
pub struct SparseNewton {
    n: usize,
    entries: Triplets,
    pattern: Option<SparsePattern>,
    lu: Option<faer::sparse::linalg::solvers::Lu<usize, f64>>,
}

struct SparsePattern {
    rows: Vec<usize>,
    cols: Vec<usize>,
    structure: faer::sparse::SymbolicSparseColMat<usize>,
    order: faer::sparse::Argsort<usize>,
    symbolic: faer::sparse::linalg::solvers::SymbolicLu<usize>,
}

impl SparseNewton {
    /// An empty sparse Newton matrix of `n` unknowns; the pattern comes with the first assembly.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            entries: Triplets::default(),
            pattern: None,
            lu: None,
        }
    }

    fn build_pattern(&self) -> Option<SparsePattern> {
        let pairs: Vec<faer::sparse::Pair<usize, usize>> = self
            .entries
            .rows
            .iter()
            .zip(&self.entries.cols)
            .map(|(&row, &col)| faer::sparse::Pair { row, col })
            .collect();
        let (structure, order) =
            faer::sparse::SymbolicSparseColMat::try_new_from_indices(self.n, self.n, &pairs)
                .ok()?;
        let symbolic =
            faer::sparse::linalg::solvers::SymbolicLu::try_new(structure.as_ref()).ok()?;
        Some(SparsePattern {
            rows: self.entries.rows.clone(),
            cols: self.entries.cols.clone(),
            structure,
            order,
            symbolic,
        })
    }
}

impl NewtonMatrix for SparseNewton {
    fn factor(&mut self, fill: &mut dyn FnMut(&mut dyn Sink)) -> bool {
        self.entries.clear();
        fill(&mut self.entries);
        // The elements emit the same entries in the same order at every assembly (a property
        // of the assembly, checked in full in debug builds); a different count rebuilds.
        let same = self.pattern.as_ref().is_some_and(|p| {
            debug_assert!(
                p.rows.len() != self.entries.rows.len()
                    || (p.rows == self.entries.rows && p.cols == self.entries.cols)
            );
            p.rows.len() == self.entries.rows.len()
        });
        if !same {
            self.pattern = self.build_pattern();
        }
        let Some(p) = &self.pattern else {
            return false;
        };
        let Ok(a) = faer::sparse::SparseColMat::new_from_argsort(
            p.structure.clone(),
            &p.order,
            &self.entries.vals,
        ) else {
            return false;
        };
        self.lu = faer::sparse::linalg::solvers::Lu::try_new_with_symbolic(
            p.symbolic.clone(),
            a.as_ref(),
        )
        .ok();
        self.lu.is_some()
    }

    fn solve(&mut self, b: &[f64]) -> Option<Vec<f64>> {
        let lu = self.lu.as_ref()?;
        let rhs = faer::MatRef::from_column_major_slice(b, b.len(), 1);
        let x = lu.solve(rhs);
        let out: Vec<f64> = (0..b.len()).map(|i| x[(i, 0)]).collect();
        out.iter().all(|v| v.is_finite()).then_some(out)
    }

    fn reuse_across_steps(&self) -> bool {
        true
    }
}
