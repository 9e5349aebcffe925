//! A bounds-checked front to the `gemm` crate's matrix product (the kernel burn-flex itself
//! uses), for strided views of `f32` slices.

/// A read-only matrix view: element `(i, j)` is `data[i * row_stride + j * col_stride]`.
/// Strides let one buffer be read as its own transpose without a copy.
#[derive(Clone, Copy, Debug)]
pub struct MatRef<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

impl<'a> MatRef<'a> {
    /// A row-major `rows x cols` matrix over the start of `data`.
    ///
    /// # Panics
    /// If `data` is shorter than `rows * cols`.
    pub fn row_major(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self::strided(data, rows, cols, cols, 1)
    }

    /// The transpose of the row-major `cols x rows` matrix over `data`: a `rows x cols` view.
    ///
    /// # Panics
    /// If `data` is shorter than `rows * cols`.
    pub fn transposed(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self::strided(data, rows, cols, 1, rows)
    }

    /// A `rows x cols` view whose element `(i, j)` is `data[i * row_stride + j * col_stride]`.
    ///
    /// # Panics
    /// If the last element lies past the end of `data`.
    pub fn strided(data: &'a [f32], rows: usize, cols: usize, row_stride: usize, col_stride: usize) -> Self {
        assert!(
            rows == 0 || cols == 0 || last_index(rows, cols, row_stride, col_stride) < data.len(),
            "matrix view {rows}x{cols} (strides {row_stride}, {col_stride}) past a buffer of {}",
            data.len()
        );
        Self {
            data,
            rows,
            cols,
            row_stride,
            col_stride,
        }
    }
}

/// A writable row-major matrix view whose rows are `row_stride >= cols` apart, so no two
/// elements alias.
#[derive(Debug)]
pub struct MatMut<'a> {
    data: &'a mut [f32],
    rows: usize,
    cols: usize,
    row_stride: usize,
}

impl<'a> MatMut<'a> {
    /// A row-major `rows x cols` matrix over the start of `data`.
    ///
    /// # Panics
    /// If `data` is shorter than `rows * cols`.
    pub fn row_major(data: &'a mut [f32], rows: usize, cols: usize) -> Self {
        assert!(
            rows * cols <= data.len(),
            "matrix {rows}x{cols} past a buffer of {}",
            data.len()
        );
        Self {
            data,
            rows,
            cols,
            row_stride: cols,
        }
    }
}

/// Whether a product adds to what the destination holds or overwrites it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Accumulate {
    /// `dst = lhs rhs`.
    No,
    /// `dst += lhs rhs`.
    Yes,
}

/// `dst = lhs x rhs` or `dst += lhs x rhs`, on every rayon thread.
///
/// # Panics
/// If the shapes do not chain (`lhs` is `m x k`, `rhs` `k x n`, `dst` `m x n`).
pub fn matmul(dst: MatMut<'_>, accumulate: Accumulate, lhs: MatRef<'_>, rhs: MatRef<'_>) {
    product(dst, accumulate, lhs, rhs, gemm::Parallelism::Rayon(0));
}

/// [`matmul`] on the calling thread alone, for callers that run several products side by side.
///
/// # Panics
/// As [`matmul`].
pub fn matmul_serial(dst: MatMut<'_>, accumulate: Accumulate, lhs: MatRef<'_>, rhs: MatRef<'_>) {
    product(dst, accumulate, lhs, rhs, gemm::Parallelism::None);
}

// The crate denies `unsafe_code`; this function holds its one `unsafe` block.
#[allow(unsafe_code)]
fn product(
    dst: MatMut<'_>,
    accumulate: Accumulate,
    lhs: MatRef<'_>,
    rhs: MatRef<'_>,
    parallelism: gemm::Parallelism,
) {
    let (m, n, k) = (dst.rows, dst.cols, lhs.cols);
    assert!(
        lhs.rows == m && rhs.rows == k && rhs.cols == n,
        "matmul: {}x{} times {}x{} into {m}x{n}",
        lhs.rows,
        lhs.cols,
        rhs.rows,
        rhs.cols
    );
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if accumulate == Accumulate::No {
            for row in dst.data.chunks_mut(dst.row_stride).take(m) {
                row[..n].fill(0.0);
            }
        }
        return;
    }
    let stride = |s: usize| isize::try_from(s).expect("a stride fits isize");
    // SAFETY: `gemm::gemm` reads `lhs` at `i * lhs_rs + p * lhs_cs` for i < m, p < k, `rhs`
    // at `p * rhs_rs + j * rhs_cs` for p < k, j < n and writes `dst` at `i * dst_rs + j` for
    // i < m, j < n. The constructors asserted that each largest such offset lies inside its
    // slice, and `dst` is an exclusive borrow whose rows (row_stride >= cols) do not
    // overlap, so no write aliases a read or another write. Why not a safe alternative:
    // this is the kernel burn-flex runs (already a dependency); a safe matmul of our own
    // would be several times slower, and the U-Net's time is 90% these products
    // (BENCHMARKS.md, "GEMM convolution").
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.data.as_mut_ptr(),
            1,
            stride(dst.row_stride),
            accumulate == Accumulate::Yes,
            lhs.data.as_ptr(),
            stride(lhs.col_stride),
            stride(lhs.row_stride),
            rhs.data.as_ptr(),
            stride(rhs.col_stride),
            stride(rhs.row_stride),
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// The largest offset a `rows x cols` view with these strides reads.
fn last_index(rows: usize, cols: usize, row_stride: usize, col_stride: usize) -> usize {
    if rows == 0 || cols == 0 {
        0
    } else {
        (rows - 1) * row_stride + (cols - 1) * col_stride
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: &[f32], b: &[f32], m: usize, k: usize, n: usize) -> Vec<f32> {
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                c[i * n + j] = (0..k).map(|p| a[i * k + p] * b[p * n + j]).sum();
            }
        }
        c
    }

    /// Plain, transposed and accumulated products agree with the textbook triple loop.
    #[test]
    fn products_match_the_definition() {
        let (m, k, n) = (7, 5, 9);
        let a: Vec<f32> = (0..m * k).map(|i| (i % 11) as f32 - 5.0).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i % 7) as f32 * 0.5 - 1.0).collect();
        let want = naive(&a, &b, m, k, n);

        let mut c = vec![f32::NAN; m * n];
        matmul(
            MatMut::row_major(&mut c, m, n),
            Accumulate::No,
            MatRef::row_major(&a, m, k),
            MatRef::row_major(&b, k, n),
        );
        assert_eq!(c, want);

        // aᵀ stored as k x m, read back transposed.
        let at: Vec<f32> = (0..k * m).map(|i| a[(i % m) * k + i / m]).collect();
        matmul(
            MatMut::row_major(&mut c, m, n),
            Accumulate::Yes,
            MatRef::transposed(&at, m, k),
            MatRef::row_major(&b, k, n),
        );
        let twice: Vec<f32> = want.iter().map(|v| 2.0 * v).collect();
        assert_eq!(c, twice);
    }

    #[test]
    #[should_panic(expected = "past a buffer")]
    fn a_view_past_its_buffer_is_refused() {
        let a = vec![0.0; 5];
        let _ = MatRef::row_major(&a, 2, 3);
    }
}
