/* The discrete algebraic Riccati equation (what scipy.linalg.solve_discrete_are does in lqg.py).
 *
 *     A'XA - X - (A'XB + S)(R + B'XB)^-1 (B'XA + S') + Q = 0,   X the stabilizing solution.
 *
 * Method: the structure-preserving doubling algorithm (SDA; Chu, Fan, Lin and Wang, 2004; Lin and
 * Xu, 2006). Why this one: it works on n x n matrices only (no 2n x 2n generalized Schur form and
 * no eigenvalue reordering, which is what a C99 libm-only code would otherwise have to write),
 * it converges quadratically, H_k = X_(2^k) of the Riccati recursion from X_0 = 0 so k iterations
 * cover 2^k steps, every iterate keeps the symmetric positive semidefinite structure of G and H
 * (each step inverts I + G H with G, H >= 0, whose eigenvalues are >= 1, so the LU with partial
 * pivoting never meets a singular matrix), and it needs no initial stabilizing gain.
 * The cross term is transformed away first: A <- A - B R^-1 S', Q <- Q - S R^-1 S' (with the
 * weights of the l = 0 design this Q is the Schur complement of a positive semidefinite cost,
 * hence >= 0 again). Then A_0 = A, G_0 = B R^-1 B', H_0 = Q and
 *     W = I + G_k H_k,   A_(k+1) = A_k W^-1 A_k,   G_(k+1) = G_k + A_k W^-1 G_k A_k',
 *     H_(k+1) = H_k + A_k' H_k W^-1 A_k.
 * Convergence test: ||H_(k+1) - H_k||_1 <= SP_RICCATI_TOLERANCE ||H_(k+1)||_1. The change is the
 * computed update A_k' H_k W^-1 A_k itself, which shrinks with A_k (like rho^(2^k), rho the
 * spectral radius of the closed loop), so it cannot stall at the rounding level of H; with the
 * quadratic convergence the error left after a change of 1e-14 is far below rounding.
 * Iteration cap: SP_RICCATI_MAX_ITERATIONS (2^60 recursion steps); reaching it, or a non-finite
 * iterate, returns SP_ERROR_RICCATI_NOT_CONVERGED: the equation has no stabilizing solution or
 * the closed loop is marginal (an eigenvalue on the unit circle).
 */
#ifndef SP_RICCATI_H
#define SP_RICCATI_H

#include <stddef.h>

#include "sp_alloc.h"
#include "sp_errors.h"

#define SP_RICCATI_MAX_ITERATIONS 60
#define SP_RICCATI_TOLERANCE 1e-14

typedef struct sp_riccati_info {
    int iterations;         /* doubling steps taken */
    double relative_change; /* ||H_(k+1) - H_k||_1 / ||H_(k+1)||_1 of the last step */
} sp_riccati_info;

/* Scratch of sp_solve_discrete_are for up to n states and p inputs (p <= n). */
typedef struct sp_dare_workspace {
    size_t n, p;
    double *A, *G, *H, *W, *RHS, *T, *U, *Anew, *Bt, *St, *L;
    size_t *pivots;
    void *block_, *pivot_block_;
} sp_dare_workspace;

sp_status sp_dare_workspace_create(size_t n, size_t p, const sp_allocator *allocator, sp_dare_workspace *out);
void sp_dare_workspace_free(sp_dare_workspace *workspace, const sp_allocator *allocator);

/* Solve the DARE for X (n x n, symmetric). A n x n, B n x p, Q n x n symmetric, R p x p symmetric
 * positive definite, S n x p or NULL (no cross term); all row-major and contiguous. info may be
 * NULL. Returns SP_ERROR_NOT_POSITIVE_DEFINITE if R is not, SP_ERROR_RICCATI_NOT_CONVERGED as
 * above, SP_ERROR_SIZE if the workspace is too small. */
sp_status sp_solve_discrete_are(size_t n, size_t p, const double *A, const double *B, const double *Q,
                                const double *R, const double *S, double *X, sp_dare_workspace *workspace,
                                sp_riccati_info *info);

#endif
