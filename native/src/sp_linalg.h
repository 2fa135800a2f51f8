/* Small dense linear algebra on row-major matrices (what numpy and scipy.linalg do in the Python core).
 *
 * A matrix is a pointer to its first element and a leading dimension ld (elements between the
 * starts of two rows, >= the number of columns), so that blocks of a larger matrix can be passed.
 * No function allocates; outputs must not alias inputs unless stated.
 */
#ifndef SP_LINALG_H
#define SP_LINALG_H

#include <stddef.h>

#include "sp_errors.h"

/* C = alpha op(A) op(B) + beta C, with op(A) m x k, op(B) k x n and C m x n.
 * op(X) = X if trans_x == 0, X' otherwise (X is then stored k x m, resp. n x k).
 * When beta == 0, C is not read (it may hold garbage). */
void sp_gemm(int trans_a, int trans_b, size_t m, size_t n, size_t k, double alpha, const double *A,
             size_t lda, const double *B, size_t ldb, double beta, double *C, size_t ldc);

/* y = alpha op(A) x + beta y with A stored m x n (op(A) = A: y has m entries; A': n entries).
 * When beta == 0, y is not read. */
void sp_gemv(int trans_a, size_t m, size_t n, double alpha, const double *A, size_t lda, const double *x,
             double beta, double *y);

/* x' y over n entries, summed in index order. */
double sp_dot(size_t n, const double *x, const double *y);

/* LU factorization with partial (row) pivoting, in place: P A = L U with unit lower L.
 * pivots[j] is the row swapped with row j at step j. SP_ERROR_SINGULAR on a zero or
 * non-finite pivot. */
sp_status sp_lu_factor(size_t n, double *A, size_t lda, size_t *pivots);

/* Solve A X = B in place (B n x nrhs, overwritten by X) with the factors of sp_lu_factor. */
void sp_lu_solve(size_t n, const double *LU, size_t lda, const size_t *pivots, size_t nrhs, double *B,
                 size_t ldb);

/* Cholesky factorization A = L L' of a symmetric positive definite matrix, in place: the lower
 * triangle becomes L (the strict upper triangle is left alone). Only the lower triangle of A is
 * read. SP_ERROR_NOT_POSITIVE_DEFINITE on a pivot that is not > 0 and finite. */
sp_status sp_cholesky_factor(size_t n, double *A, size_t lda);

/* Solve L L' X = B in place (B n x nrhs) with the factor of sp_cholesky_factor. */
void sp_cholesky_solve(size_t n, const double *L, size_t lda, size_t nrhs, double *B, size_t ldb);

/* Solve L Y = B in place (forward substitution only; B n x nrhs). */
void sp_cholesky_forward(size_t n, const double *L, size_t lda, size_t nrhs, double *B, size_t ldb);

/* A = (A + A') / 2 in place (n x n). */
void sp_symmetrize(size_t n, double *A, size_t lda);

/* Maximum absolute column sum (the 1-norm) of an m x n matrix. */
double sp_norm1(size_t m, size_t n, const double *A, size_t lda);

/* 1 if all m x n entries are finite, else 0. */
int sp_all_finite(size_t m, size_t n, const double *A, size_t lda);

/* B = A (m x n); B = A' (A m x n, B n x m); A = 0; A = I (n x n). */
void sp_copy(size_t m, size_t n, const double *A, size_t lda, double *B, size_t ldb);
void sp_transpose(size_t m, size_t n, const double *A, size_t lda, double *B, size_t ldb);
void sp_zero(size_t m, size_t n, double *A, size_t lda);
void sp_identity(size_t n, double *A, size_t lda);

#endif
