//! Compressed sparse rows: the storage of transition and observation matrices.

/// A sparse matrix in compressed-row form, with sorted column indices in every row.
#[derive(Debug, Clone, PartialEq)]
pub struct SparseMatrix {
    n_rows: usize,
    n_cols: usize,
    row_ptr: Vec<usize>,
    cols: Vec<u32>,
    vals: Vec<f64>,
}

/// A [`SparseMatrix`] built one row at a time, with [`SparseMatrix::from_rows`]'s rules for each
/// row, without holding the rows apart first.
#[derive(Debug, Clone)]
pub struct RowsBuilder {
    n_cols: usize,
    row_ptr: Vec<usize>,
    cols: Vec<u32>,
    vals: Vec<f64>,
    scratch: Vec<(usize, f64)>,
}

impl RowsBuilder {
    /// An empty matrix of `n_cols` columns.
    pub fn new(n_cols: usize) -> Self {
        RowsBuilder {
            n_cols,
            row_ptr: vec![0],
            cols: Vec::new(),
            vals: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// Appends a row of `(column, value)` pairs: columns sorted, zero values dropped, a
    /// duplicate column keeping the last value given.
    ///
    /// # Panics
    /// When a column is `>= n_cols` (callers validate user data first).
    pub fn push_row(&mut self, row: impl IntoIterator<Item = (usize, f64)>) {
        let scratch = &mut self.scratch;
        scratch.clear();
        scratch.extend(row);
        // stable sort keeps the order of duplicates, so the scan below can keep the last one
        // (already sorted rows, the usual case, cost one pass)
        if !scratch.is_sorted_by_key(|&(c, _)| c) {
            scratch.sort_by_key(|&(c, _)| c);
        }
        let mut i = 0;
        while i < scratch.len() {
            let mut j = i;
            while j + 1 < scratch.len() && scratch[j + 1].0 == scratch[i].0 {
                j += 1;
            }
            let (c, v) = scratch[j];
            assert!(c < self.n_cols, "column {c} out of range {}", self.n_cols);
            if v != 0.0 {
                self.cols.push(c as u32);
                self.vals.push(v);
            }
            i = j + 1;
        }
        self.row_ptr.push(self.cols.len());
    }

    /// The matrix of the rows pushed.
    pub fn finish(self) -> SparseMatrix {
        SparseMatrix {
            n_rows: self.row_ptr.len() - 1,
            n_cols: self.n_cols,
            row_ptr: self.row_ptr,
            cols: self.cols,
            vals: self.vals,
        }
    }
}

impl SparseMatrix {
    /// Builds a matrix from rows of `(column, value)` pairs. Columns are sorted and zero values
    /// dropped; duplicate columns keep the last value given.
    ///
    /// # Panics
    /// When a column is `>= n_cols` (callers validate user data first).
    pub fn from_rows<R>(n_cols: usize, rows: impl IntoIterator<Item = R>) -> Self
    where
        R: IntoIterator<Item = (usize, f64)>,
    {
        let mut b = RowsBuilder::new(n_cols);
        for row in rows {
            b.push_row(row);
        }
        b.finish()
    }

    /// The number of rows.
    pub fn n_rows(&self) -> usize {
        self.n_rows
    }

    /// The number of columns.
    pub fn n_cols(&self) -> usize {
        self.n_cols
    }

    /// The number of stored (non-zero) entries.
    pub fn nnz(&self) -> usize {
        self.vals.len()
    }

    /// Row `i` as parallel slices of column indices and values.
    #[inline]
    pub fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let (a, b) = (self.row_ptr[i], self.row_ptr[i + 1]);
        (&self.cols[a..b], &self.vals[a..b])
    }

    /// The index range of row `i` in the entry arrays.
    #[inline]
    pub fn row_range(&self, i: usize) -> std::ops::Range<usize> {
        self.row_ptr[i]..self.row_ptr[i + 1]
    }

    /// Entry `(i, j)`, zero when not stored.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (c, v) = self.row(i);
        match c.binary_search(&(j as u32)) {
            Ok(k) => v[k],
            Err(_) => 0.0,
        }
    }

    /// The position of entry `(i, j)` in the entry arrays, if it is stored.
    pub fn position(&self, i: usize, j: usize) -> Option<usize> {
        let r = self.row_range(i);
        self.cols[r.clone()]
            .binary_search(&(j as u32))
            .ok()
            .map(|k| r.start + k)
    }

    /// The sum of row `i`.
    pub fn row_sum(&self, i: usize) -> f64 {
        self.row(i).1.iter().sum()
    }

    /// Iterates `(column, value)` over row `i`.
    pub fn row_iter(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (c, v) = self.row(i);
        c.iter().zip(v).map(|(&c, &v)| (c as usize, v))
    }

    /// The same rows with column `c` of row `i` renamed `f(i, c)`, `n_cols` columns in all. `f`
    /// must keep each row's columns in increasing order and below `n_cols` (checked in debug
    /// builds): the layout and the values are copied as they are.
    pub(crate) fn with_columns(&self, n_cols: usize, f: impl Fn(usize, usize) -> u32) -> Self {
        let mut cols = Vec::with_capacity(self.cols.len());
        for i in 0..self.n_rows {
            for k in self.row_range(i) {
                cols.push(f(i, self.cols[k] as usize));
            }
            debug_assert!(cols[self.row_range(i)].is_sorted_by(|a, b| a < b));
        }
        debug_assert!(cols.iter().all(|&c| (c as usize) < n_cols));
        SparseMatrix {
            n_rows: self.n_rows,
            n_cols,
            row_ptr: self.row_ptr.clone(),
            cols,
            vals: self.vals.clone(),
        }
    }

    /// The columns of all the rows, in storage order.
    pub(crate) fn columns(&self) -> impl Iterator<Item = usize> + '_ {
        self.cols.iter().map(|&c| c as usize)
    }

    /// The transpose, in compressed-row form.
    pub fn transpose(&self) -> SparseMatrix {
        let mut counts = vec![0usize; self.n_cols + 1];
        for &c in &self.cols {
            counts[c as usize + 1] += 1;
        }
        for j in 0..self.n_cols {
            counts[j + 1] += counts[j];
        }
        let row_ptr = counts.clone();
        let mut next = counts;
        let mut cols = vec![0u32; self.nnz()];
        let mut vals = vec![0.0; self.nnz()];
        for i in 0..self.n_rows {
            for k in self.row_range(i) {
                let j = self.cols[k] as usize;
                let dst = next[j];
                next[j] += 1;
                cols[dst] = i as u32;
                vals[dst] = self.vals[k];
            }
        }
        SparseMatrix {
            n_rows: self.n_cols,
            n_cols: self.n_rows,
            row_ptr,
            cols,
            vals,
        }
    }

    /// `out = self · x` (rows dotted with a dense vector).
    pub fn mul_vec(&self, x: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate().take(self.n_rows) {
            let (c, v) = self.row(i);
            *o = c.iter().zip(v).map(|(&c, &v)| v * x[c as usize]).sum();
        }
    }

    /// Samples a column of row `i` with probability proportional to its value, from a uniform
    /// draw `u` in `[0, 1)`. Returns `None` for an empty row.
    #[inline]
    pub fn sample_row(&self, i: usize, u: f64) -> Option<usize> {
        let (c, v) = self.row(i);
        let total: f64 = if c.len() == 1 { v[0] } else { v.iter().sum() };
        let mut target = u * total;
        for (&c, &p) in c.iter().zip(v) {
            if target < p {
                return Some(c as usize);
            }
            target -= p;
        }
        c.last().map(|&c| c as usize)
    }
}

/// Numbers the keys below `n` that `used` names, in increasing order: per key its number
/// (`u32::MAX` for a key never named), and the keys named, in order. The table renames columns
/// with [`SparseMatrix::with_columns`] when only some of them occur.
pub(crate) fn number_used(
    n: usize,
    used: impl IntoIterator<Item = usize>,
) -> (Vec<u32>, Vec<usize>) {
    let mut number = vec![u32::MAX; n];
    for k in used {
        number[k] = 0;
    }
    let mut keys = Vec::new();
    for (k, slot) in number.iter_mut().enumerate() {
        if *slot == 0 {
            *slot = keys.len() as u32;
            keys.push(k);
        }
    }
    (number, keys)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builds_sorted_rows_and_transposes() {
        let m = SparseMatrix::from_rows(3, vec![vec![(2, 0.5), (0, 0.5)], vec![], vec![(1, 1.0)]]);
        assert_eq!(m.row(0), (&[0u32, 2][..], &[0.5, 0.5][..]));
        assert_eq!(m.nnz(), 3);
        assert_eq!(m.get(2, 1), 1.0);
        assert_eq!(m.get(1, 1), 0.0);
        let t = m.transpose();
        assert_eq!(t.get(2, 0), 0.5);
        assert_eq!(t.get(1, 2), 1.0);
        assert_eq!(t.transpose(), m);
    }

    #[test]
    fn duplicates_keep_the_last_value_and_zeros_vanish() {
        let m = SparseMatrix::from_rows(2, vec![vec![(1, 0.3), (1, 0.7), (0, 0.0)]]);
        assert_eq!(m.row(0), (&[1u32][..], &[0.7][..]));
    }

    #[test]
    fn samples_by_weight() {
        let m = SparseMatrix::from_rows(3, vec![vec![(0, 0.25), (2, 0.75)]]);
        assert_eq!(m.sample_row(0, 0.1), Some(0));
        assert_eq!(m.sample_row(0, 0.3), Some(2));
        assert_eq!(m.sample_row(0, 0.999_999), Some(2));
    }
}
