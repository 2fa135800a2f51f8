#include "sp_linalg.h"

#include <math.h>

/* Inner-dimension chunk of sp_gemm: one packed panel of op(B) (SP_GEMM_KC x 4 doubles, 8 kB) lives
 * on the stack, so the product needs no workspace and allocates nothing. */
#define SP_GEMM_KC 256

/* A 4 x 4 block of op(A) op(B) over kc terms: four rows of op(A) (row r starts at a[r], its
 * entries pas apart) against a packed panel (4 entries per term). Sixteen independent sums keep
 * the floating-point units busy; every sum runs over p in order (results do not depend on the
 * blocking). */
static void kernel_4x4(size_t kc, const double *a0, const double *a1, const double *a2, const double *a3,
                       size_t pas, const double *panel, double *acc)
{
    double c00 = 0.0, c01 = 0.0, c02 = 0.0, c03 = 0.0;
    double c10 = 0.0, c11 = 0.0, c12 = 0.0, c13 = 0.0;
    double c20 = 0.0, c21 = 0.0, c22 = 0.0, c23 = 0.0;
    double c30 = 0.0, c31 = 0.0, c32 = 0.0, c33 = 0.0;
    size_t p;
    for (p = 0; p < kc; ++p) {
        const double *b = panel + 4 * p;
        const double b0 = b[0], b1 = b[1], b2 = b[2], b3 = b[3];
        const double x0 = a0[p * pas], x1 = a1[p * pas], x2 = a2[p * pas], x3 = a3[p * pas];
        c00 += x0 * b0; c01 += x0 * b1; c02 += x0 * b2; c03 += x0 * b3;
        c10 += x1 * b0; c11 += x1 * b1; c12 += x1 * b2; c13 += x1 * b3;
        c20 += x2 * b0; c21 += x2 * b1; c22 += x2 * b2; c23 += x2 * b3;
        c30 += x3 * b0; c31 += x3 * b1; c32 += x3 * b2; c33 += x3 * b3;
    }
    acc[0] = c00; acc[1] = c01; acc[2] = c02; acc[3] = c03;
    acc[4] = c10; acc[5] = c11; acc[6] = c12; acc[7] = c13;
    acc[8] = c20; acc[9] = c21; acc[10] = c22; acc[11] = c23;
    acc[12] = c30; acc[13] = c31; acc[14] = c32; acc[15] = c33;
}

void sp_gemm(int trans_a, int trans_b, size_t m, size_t n, size_t k, double alpha, const double *A,
             size_t lda, const double *B, size_t ldb, double beta, double *C, size_t ldc)
{
    /* op(A)(i, p) = A[i * ras + p * pas]; op(B)(p, j) = B[p * pbs + j * jbs]. */
    const size_t ras = trans_a ? 1 : lda, pas = trans_a ? lda : 1;
    const size_t pbs = trans_b ? 1 : ldb, jbs = trans_b ? ldb : 1;
    double panel[SP_GEMM_KC * 4];
    double acc[16];
    size_t i0, j0, p0, i, j, p, r, c;

    if (m == 0 || n == 0) {
        return;
    }
    if (k == 0 || alpha == 0.0) {
        for (i = 0; i < m; ++i) {
            for (j = 0; j < n; ++j) {
                C[i * ldc + j] = beta == 0.0 ? 0.0 : beta * C[i * ldc + j];
            }
        }
        return;
    }
    for (j0 = 0; j0 < n; j0 += 4) {
        const size_t nj = n - j0 < 4 ? n - j0 : 4;
        for (p0 = 0; p0 < k; p0 += SP_GEMM_KC) {
            const size_t kc = k - p0 < SP_GEMM_KC ? k - p0 : SP_GEMM_KC;
            const int first = p0 == 0;
            for (p = 0; p < kc; ++p) {
                for (c = 0; c < 4; ++c) {
                    panel[4 * p + c] = c < nj ? B[(p0 + p) * pbs + (j0 + c) * jbs] : 0.0;
                }
            }
            for (i0 = 0; i0 < m; i0 += 4) {
                const size_t ni = m - i0 < 4 ? m - i0 : 4;
                const double *a = A + p0 * pas;
                if (ni == 4) {
                    kernel_4x4(kc, a + i0 * ras, a + (i0 + 1) * ras, a + (i0 + 2) * ras, a + (i0 + 3) * ras,
                               pas, panel, acc);
                } else {
                    for (r = 0; r < ni; ++r) {
                        const double *ar = a + (i0 + r) * ras;
                        for (c = 0; c < 4; ++c) {
                            double sum = 0.0;
                            for (p = 0; p < kc; ++p) {
                                sum += ar[p * pas] * panel[4 * p + c];
                            }
                            acc[4 * r + c] = sum;
                        }
                    }
                }
                for (r = 0; r < ni; ++r) {
                    double *row = C + (i0 + r) * ldc + j0;
                    for (c = 0; c < nj; ++c) {
                        const double term = alpha * acc[4 * r + c];
                        if (!first) {
                            row[c] += term;
                        } else if (beta == 0.0) {
                            row[c] = term;
                        } else {
                            row[c] = term + beta * row[c];
                        }
                    }
                }
            }
        }
    }
}

void sp_gemv(int trans_a, size_t m, size_t n, double alpha, const double *A, size_t lda, const double *x,
             double beta, double *y)
{
    size_t i, j;
    if (!trans_a) {
        /* Four rows at a time: independent sums, each still in column order. */
        for (i = 0; i + 4 <= m; i += 4) {
            const double *r0 = A + i * lda, *r1 = r0 + lda, *r2 = r1 + lda, *r3 = r2 + lda;
            double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
            for (j = 0; j < n; ++j) {
                s0 += r0[j] * x[j];
                s1 += r1[j] * x[j];
                s2 += r2[j] * x[j];
                s3 += r3[j] * x[j];
            }
            y[i] = beta == 0.0 ? alpha * s0 : alpha * s0 + beta * y[i];
            y[i + 1] = beta == 0.0 ? alpha * s1 : alpha * s1 + beta * y[i + 1];
            y[i + 2] = beta == 0.0 ? alpha * s2 : alpha * s2 + beta * y[i + 2];
            y[i + 3] = beta == 0.0 ? alpha * s3 : alpha * s3 + beta * y[i + 3];
        }
        for (; i < m; ++i) {
            const double s = sp_dot(n, A + i * lda, x);
            y[i] = beta == 0.0 ? alpha * s : alpha * s + beta * y[i];
        }
        return;
    }
    for (j = 0; j < n; ++j) {
        y[j] = beta == 0.0 ? 0.0 : beta * y[j];
    }
    for (i = 0; i < m; ++i) {
        const double xi = alpha * x[i];
        const double *row = A + i * lda;
        for (j = 0; j < n; ++j) {
            y[j] += row[j] * xi;
        }
    }
}

double sp_dot(size_t n, const double *x, const double *y)
{
    double sum = 0.0;
    size_t i;
    for (i = 0; i < n; ++i) {
        sum += x[i] * y[i];
    }
    return sum;
}

sp_status sp_lu_factor(size_t n, double *A, size_t lda, size_t *pivots)
{
    size_t i, j, c;
    for (j = 0; j < n; ++j) {
        size_t best = j;
        double largest = fabs(A[j * lda + j]);
        double *pivot_row;
        for (i = j + 1; i < n; ++i) {
            const double v = fabs(A[i * lda + j]);
            if (v > largest) {
                largest = v;
                best = i;
            }
        }
        pivots[j] = best;
        if (!(largest > 0.0) || !isfinite(largest)) {
            return SP_ERROR_SINGULAR;
        }
        if (best != j) {
            double *a = A + j * lda, *b = A + best * lda;
            for (c = 0; c < n; ++c) {
                const double t = a[c];
                a[c] = b[c];
                b[c] = t;
            }
        }
        pivot_row = A + j * lda;
        for (i = j + 1; i < n; ++i) {
            double *row = A + i * lda;
            const double l = row[j] / pivot_row[j];
            row[j] = l;
            if (l != 0.0) {
                for (c = j + 1; c < n; ++c) {
                    row[c] -= l * pivot_row[c];
                }
            }
        }
    }
    return SP_OK;
}

void sp_lu_solve(size_t n, const double *LU, size_t lda, const size_t *pivots, size_t nrhs, double *B,
                 size_t ldb)
{
    size_t i, p, c;
    for (i = 0; i < n; ++i) {
        if (pivots[i] != i) {
            double *a = B + i * ldb, *b = B + pivots[i] * ldb;
            for (c = 0; c < nrhs; ++c) {
                const double t = a[c];
                a[c] = b[c];
                b[c] = t;
            }
        }
    }
    /* Row operations on B: the inner loops run along contiguous rows. */
    for (i = 1; i < n; ++i) {
        double *row = B + i * ldb;
        for (p = 0; p < i; ++p) {
            const double l = LU[i * lda + p];
            if (l != 0.0) {
                const double *src = B + p * ldb;
                for (c = 0; c < nrhs; ++c) {
                    row[c] -= l * src[c];
                }
            }
        }
    }
    for (i = n; i-- > 0;) {
        double *row = B + i * ldb;
        const double d = LU[i * lda + i];
        for (p = i + 1; p < n; ++p) {
            const double u = LU[i * lda + p];
            if (u != 0.0) {
                const double *src = B + p * ldb;
                for (c = 0; c < nrhs; ++c) {
                    row[c] -= u * src[c];
                }
            }
        }
        for (c = 0; c < nrhs; ++c) {
            row[c] /= d;
        }
    }
}

sp_status sp_cholesky_factor(size_t n, double *A, size_t lda)
{
    size_t i, j, p;
    for (j = 0; j < n; ++j) {
        double d = A[j * lda + j];
        for (p = 0; p < j; ++p) {
            d -= A[j * lda + p] * A[j * lda + p];
        }
        if (!(d > 0.0) || !isfinite(d)) {
            return SP_ERROR_NOT_POSITIVE_DEFINITE;
        }
        d = sqrt(d);
        A[j * lda + j] = d;
        for (i = j + 1; i < n; ++i) {
            double s = A[i * lda + j];
            for (p = 0; p < j; ++p) {
                s -= A[i * lda + p] * A[j * lda + p];
            }
            A[i * lda + j] = s / d;
        }
    }
    return SP_OK;
}

void sp_cholesky_forward(size_t n, const double *L, size_t lda, size_t nrhs, double *B, size_t ldb)
{
    size_t i, p, c;
    for (i = 0; i < n; ++i) {
        double *row = B + i * ldb;
        for (p = 0; p < i; ++p) {
            const double l = L[i * lda + p];
            const double *src = B + p * ldb;
            for (c = 0; c < nrhs; ++c) {
                row[c] -= l * src[c];
            }
        }
        for (c = 0; c < nrhs; ++c) {
            row[c] /= L[i * lda + i];
        }
    }
}

void sp_cholesky_solve(size_t n, const double *L, size_t lda, size_t nrhs, double *B, size_t ldb)
{
    size_t i, p, c;
    sp_cholesky_forward(n, L, lda, nrhs, B, ldb);
    for (i = n; i-- > 0;) {
        double *row = B + i * ldb;
        for (p = i + 1; p < n; ++p) {
            const double l = L[p * lda + i];
            const double *src = B + p * ldb;
            for (c = 0; c < nrhs; ++c) {
                row[c] -= l * src[c];
            }
        }
        for (c = 0; c < nrhs; ++c) {
            row[c] /= L[i * lda + i];
        }
    }
}

void sp_symmetrize(size_t n, double *A, size_t lda)
{
    size_t i, j;
    for (i = 0; i < n; ++i) {
        for (j = i + 1; j < n; ++j) {
            const double s = 0.5 * (A[i * lda + j] + A[j * lda + i]);
            A[i * lda + j] = s;
            A[j * lda + i] = s;
        }
    }
}

double sp_norm1(size_t m, size_t n, const double *A, size_t lda)
{
    double largest = 0.0;
    size_t i, j;
    for (j = 0; j < n; ++j) {
        double sum = 0.0;
        for (i = 0; i < m; ++i) {
            sum += fabs(A[i * lda + j]);
        }
        if (sum > largest || sum != sum) {
            largest = sum;
        }
    }
    return largest;
}

int sp_all_finite(size_t m, size_t n, const double *A, size_t lda)
{
    size_t i, j;
    for (i = 0; i < m; ++i) {
        for (j = 0; j < n; ++j) {
            if (!isfinite(A[i * lda + j])) {
                return 0;
            }
        }
    }
    return 1;
}

void sp_copy(size_t m, size_t n, const double *A, size_t lda, double *B, size_t ldb)
{
    size_t i, j;
    for (i = 0; i < m; ++i) {
        for (j = 0; j < n; ++j) {
            B[i * ldb + j] = A[i * lda + j];
        }
    }
}

void sp_transpose(size_t m, size_t n, const double *A, size_t lda, double *B, size_t ldb)
{
    size_t i, j;
    for (i = 0; i < m; ++i) {
        for (j = 0; j < n; ++j) {
            B[j * ldb + i] = A[i * lda + j];
        }
    }
}

void sp_zero(size_t m, size_t n, double *A, size_t lda)
{
    size_t i, j;
    for (i = 0; i < m; ++i) {
        for (j = 0; j < n; ++j) {
            A[i * lda + j] = 0.0;
        }
    }
}

void sp_identity(size_t n, double *A, size_t lda)
{
    size_t i;
    sp_zero(n, n, A, lda);
    for (i = 0; i < n; ++i) {
        A[i * lda + i] = 1.0;
    }
}
