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
    fn add(&mut self, row: usize, col: usize, value: f64);
}

/// Column-major dense matrix used for assembly.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseMatrix {
    pub rows: usize,
    pub cols: usize,
    pub data: Vec<f64>,
}

impl DenseMatrix {
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    pub fn clear(&mut self) {
        self.data.iter_mut().for_each(|x| *x = 0.0);
    }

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
    pub inner: &'a mut dyn Sink,
    pub row: usize,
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
