//! QP data in compressed-sparse-column form with fixed sparsity (values updated in place).

/// A sparse matrix in compressed sparse column form; the pattern is fixed at construction.
#[derive(Debug, Clone, PartialEq)]
pub struct CscMatrix {
    /// Rows.
    pub nrows: usize,
    /// Columns.
    pub ncols: usize,
    /// Column pointers (length `ncols + 1`).
    pub colptr: Vec<usize>,
    /// Row index of each stored entry.
    pub rowval: Vec<usize>,
    /// Value of each stored entry.
    pub nzval: Vec<f64>,
}

impl CscMatrix {
    /// A matrix whose stored entries are the `(row, col)` where `pattern(row, col)` is true, all
    /// zero. Structural zeros stay stored (a solver set up once must see the same pattern).
    pub fn with_pattern(
        nrows: usize,
        ncols: usize,
        pattern: impl Fn(usize, usize) -> bool,
    ) -> Self {
        let mut colptr = Vec::with_capacity(ncols + 1);
        let mut rowval = Vec::new();
        colptr.push(0);
        for c in 0..ncols {
            for r in 0..nrows {
                if pattern(r, c) {
                    rowval.push(r);
                }
            }
            colptr.push(rowval.len());
        }
        let nnz = rowval.len();
        Self {
            nrows,
            ncols,
            colptr,
            rowval,
            nzval: vec![0.0; nnz],
        }
    }

    /// Index of entry `(row, col)` in `nzval`, if it is stored.
    pub fn index(&self, row: usize, col: usize) -> Option<usize> {
        if col >= self.ncols {
            return None;
        }
        (self.colptr[col]..self.colptr[col + 1]).find(|&k| self.rowval[k] == row)
    }

    /// Sets a stored entry; returns false (and does nothing) if it is not in the pattern.
    pub fn set(&mut self, row: usize, col: usize, value: f64) -> bool {
        match self.index(row, col) {
            Some(k) => {
                self.nzval[k] = value;
                true
            }
            None => false,
        }
    }

    /// Entry `(row, col)` (0 if not stored).
    pub fn get(&self, row: usize, col: usize) -> f64 {
        self.index(row, col).map_or(0.0, |k| self.nzval[k])
    }

    /// `y = self · x` (y has `nrows` entries).
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for c in 0..self.ncols {
            for k in self.colptr[c]..self.colptr[c + 1] {
                y[self.rowval[k]] += self.nzval[k] * x[c];
            }
        }
    }

    /// True if every stored entry is on or above the diagonal.
    pub fn is_upper_triangular(&self) -> bool {
        (0..self.ncols).all(|c| (self.colptr[c]..self.colptr[c + 1]).all(|k| self.rowval[k] <= c))
    }
}

/// A block of constraint rows and its cone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConeBlock {
    /// `A z = b` for the next `n` rows.
    Zero(usize),
    /// `A z ≤ b` for the next `n` rows.
    NonNeg(usize),
}

/// One QP: `min ½ zᵀPz + qᵀz` s.t. `Az + s = b, s ∈ K`. `P` holds the upper triangle.
#[derive(Debug, Clone, PartialEq)]
pub struct QpData {
    /// Quadratic cost, upper triangle, n × n.
    pub p: CscMatrix,
    /// Linear cost, n.
    pub q: Vec<f64>,
    /// Constraint matrix, m × n.
    pub a: CscMatrix,
    /// Constraint bounds, m.
    pub b: Vec<f64>,
    /// Cones, in row order, summing to m.
    pub cones: Vec<ConeBlock>,
    /// A name for every constraint row (e.g. `lean_x_max`).
    pub row_labels: Vec<&'static str>,
    /// A name for every variable.
    pub var_labels: Vec<&'static str>,
}

/// The worst constraint row at a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Violation {
    /// Row index.
    pub row: usize,
    /// Its label.
    pub label: &'static str,
    /// `(Az)_i − b_i` for an inequality (> 0 = violated), `|(Az)_i − b_i|` for an equality.
    pub amount: f64,
}

impl QpData {
    /// Number of variables.
    pub fn n(&self) -> usize {
        self.q.len()
    }

    /// Number of constraint rows.
    pub fn m(&self) -> usize {
        self.b.len()
    }

    /// Whether every value of P, q, A and b is finite (solvers answer `BadData` otherwise).
    pub fn is_finite(&self) -> bool {
        self.p
            .nzval
            .iter()
            .chain(&self.q)
            .chain(&self.a.nzval)
            .chain(&self.b)
            .all(|v| v.is_finite())
    }

    /// Checks the dimensions and the cone/label bookkeeping.
    pub fn check(&self) -> Result<(), String> {
        let (n, m) = (self.n(), self.m());
        if self.p.nrows != n || self.p.ncols != n || !self.p.is_upper_triangular() {
            return Err("P must be n × n upper triangular".into());
        }
        if self.a.nrows != m || self.a.ncols != n {
            return Err(format!(
                "A is {}×{}, expected {m}×{n}",
                self.a.nrows, self.a.ncols
            ));
        }
        let rows: usize = self
            .cones
            .iter()
            .map(|c| match c {
                ConeBlock::Zero(k) | ConeBlock::NonNeg(k) => *k,
            })
            .sum();
        if rows != m || self.row_labels.len() != m || self.var_labels.len() != n {
            return Err("cones, row labels and variable labels must match the dimensions".into());
        }
        Ok(())
    }

    /// Cost at `z`.
    pub fn cost(&self, z: &[f64]) -> f64 {
        let mut c = 0.0;
        for col in 0..self.p.ncols {
            for k in self.p.colptr[col]..self.p.colptr[col + 1] {
                let r = self.p.rowval[k];
                let v = self.p.nzval[k] * z[r] * z[col];
                c += if r == col { 0.5 * v } else { v };
            }
        }
        c + self.q.iter().zip(z).map(|(a, b)| a * b).sum::<f64>()
    }

    /// The most violated (or, if none is violated, the tightest) constraint at `z`;
    /// `None` without constraints. Allocation-free: `Az` is accumulated on the stack in blocks of
    /// rows, one pass over `A` per block.
    pub fn worst_row(&self, z: &[f64]) -> Option<Violation> {
        const BLOCK: usize = 128;
        let m = self.m();
        if m == 0 || z.len() < self.a.ncols {
            return None;
        }
        // the cone of every row, block by block
        let mut worst: Option<Violation> = None;
        let mut r0 = 0;
        while r0 < m {
            let r1 = (r0 + BLOCK).min(m);
            let mut az = [0.0; BLOCK];
            for c in 0..self.a.ncols {
                for k in self.a.colptr[c]..self.a.colptr[c + 1] {
                    let r = self.a.rowval[k];
                    if (r0..r1).contains(&r) {
                        az[r - r0] += self.a.nzval[k] * z[c];
                    }
                }
            }
            for r in r0..r1 {
                let amount = if self.row_is_equality(r) {
                    (az[r - r0] - self.b[r]).abs()
                } else {
                    az[r - r0] - self.b[r]
                };
                if worst.is_none_or(|w| amount > w.amount) {
                    worst = Some(Violation {
                        row: r,
                        label: self.row_labels[r],
                        amount,
                    });
                }
            }
            r0 = r1;
        }
        worst
    }

    /// Whether row `r` is an equality (zero cone).
    pub fn row_is_equality(&self, r: usize) -> bool {
        let mut start = 0;
        for cone in &self.cones {
            let (count, equality) = match cone {
                ConeBlock::Zero(k) => (*k, true),
                ConeBlock::NonNeg(k) => (*k, false),
            };
            if r < start + count {
                return equality;
            }
            start += count;
        }
        false
    }
}
