#include "sp_riccati.h"

#include <math.h>
#include <string.h>

#include "sp_linalg.h"

sp_status sp_dare_workspace_create(size_t n, size_t p, const sp_allocator *allocator, sp_dare_workspace *out)
{
    double *q;
    memset(out, 0, sizeof *out);
    if (p > n || n == 0 || p == 0) {
        return SP_ERROR_SIZE;
    }
    q = sp_allocate_doubles(allocator, 9 * n * n + 2 * n * p + p * p);
    out->pivots = (size_t *)allocator->allocate(allocator->context, n, sizeof(size_t));
    if (q == NULL || out->pivots == NULL) {
        sp_release(allocator, q);
        sp_release(allocator, out->pivots);
        memset(out, 0, sizeof *out);
        return SP_ERROR_OUT_OF_MEMORY;
    }
    out->block_ = q;
    out->pivot_block_ = out->pivots;
    out->n = n;
    out->p = p;
    out->A = q; q += n * n;
    out->G = q; q += n * n;
    out->H = q; q += n * n;
    out->W = q; q += n * n;
    out->T = q; q += n * n;
    out->U = q; q += n * n;
    out->Anew = q; q += n * n;
    out->RHS = q; q += 2 * n * n;
    out->Bt = q; q += n * p;
    out->St = q; q += n * p;
    out->L = q;
    return SP_OK;
}

void sp_dare_workspace_free(sp_dare_workspace *workspace, const sp_allocator *allocator)
{
    if (workspace == NULL) {
        return;
    }
    sp_release(allocator, workspace->block_);
    sp_release(allocator, workspace->pivot_block_);
    memset(workspace, 0, sizeof *workspace);
}

/* Y = X L^-T for X n x p and the Cholesky factor L (p x p) of R: Y Y' = X R^-1 X'. Uses T as
 * scratch (p x n). */
static void scale_by_cholesky(size_t n, size_t p, const double *X, const double *L, double *T, double *Y)
{
    sp_transpose(n, p, X, p, T, n);
    sp_cholesky_forward(p, L, p, n, T, n);
    sp_transpose(p, n, T, n, Y, p);
}

sp_status sp_solve_discrete_are(size_t n, size_t p, const double *A, const double *B, const double *Q,
                                const double *R, const double *S, double *X, sp_dare_workspace *ws,
                                sp_riccati_info *info)
{
    const size_t n2 = 2 * n;
    double *Ak, *Anew;
    double change = 0.0;
    int iteration;
    sp_status status;

    if (info != NULL) {
        info->iterations = 0;
        info->relative_change = 0.0;
    }
    if (ws == NULL || n > ws->n || p > ws->p || p == 0 || p > n) {
        return SP_ERROR_SIZE;
    }
    if (!sp_all_finite(n, n, A, n) || !sp_all_finite(n, p, B, p) || !sp_all_finite(n, n, Q, n) ||
        !sp_all_finite(p, p, R, p) || (S != NULL && !sp_all_finite(n, p, S, p))) {
        return SP_ERROR_NOT_FINITE;
    }

    /* G_0 = B R^-1 B' = Bt Bt' with Bt = B L^-T: positive semidefinite by construction. */
    sp_copy(p, p, R, p, ws->L, p);
    status = sp_cholesky_factor(p, ws->L, p);
    if (status != SP_OK) {
        return status;
    }
    scale_by_cholesky(n, p, B, ws->L, ws->T, ws->Bt);
    sp_gemm(0, 1, n, n, p, 1.0, ws->Bt, p, ws->Bt, p, 0.0, ws->G, n);
    sp_copy(n, n, A, n, ws->A, n);
    sp_copy(n, n, Q, n, ws->H, n);
    if (S != NULL) {
        /* A <- A - B R^-1 S' = A - Bt St',  Q <- Q - S R^-1 S' = Q - St St'. */
        scale_by_cholesky(n, p, S, ws->L, ws->T, ws->St);
        sp_gemm(0, 1, n, n, p, -1.0, ws->Bt, p, ws->St, p, 1.0, ws->A, n);
        sp_gemm(0, 1, n, n, p, -1.0, ws->St, p, ws->St, p, 1.0, ws->H, n);
    }
    sp_symmetrize(n, ws->G, n);
    sp_symmetrize(n, ws->H, n);

    Ak = ws->A;
    Anew = ws->Anew;
    for (iteration = 1; iteration <= SP_RICCATI_MAX_ITERATIONS; ++iteration) {
        double norm_h;
        size_t i;
        /* W = I + G H, then [V1 V2] = W^-1 [A G] in RHS (n x 2n). */
        sp_identity(n, ws->W, n);
        sp_gemm(0, 0, n, n, n, 1.0, ws->G, n, ws->H, n, 1.0, ws->W, n);
        status = sp_lu_factor(n, ws->W, n, ws->pivots);
        if (status != SP_OK) {
            break;
        }
        for (i = 0; i < n; ++i) {
            memcpy(ws->RHS + i * n2, Ak + i * n, n * sizeof(double));
            memcpy(ws->RHS + i * n2 + n, ws->G + i * n, n * sizeof(double));
        }
        sp_lu_solve(n, ws->W, n, ws->pivots, n2, ws->RHS, n2);

        /* H += A' (H V1); the update is the change the convergence test measures. */
        sp_gemm(0, 0, n, n, n, 1.0, ws->H, n, ws->RHS, n2, 0.0, ws->T, n);
        sp_gemm(1, 0, n, n, n, 1.0, Ak, n, ws->T, n, 0.0, ws->U, n);
        change = sp_norm1(n, n, ws->U, n);
        for (i = 0; i < n * n; ++i) {
            ws->H[i] += ws->U[i];
        }
        sp_symmetrize(n, ws->H, n);
        norm_h = sp_norm1(n, n, ws->H, n);
        if (!isfinite(change) || !isfinite(norm_h)) {
            break;
        }
        if (info != NULL) {
            info->iterations = iteration;
            info->relative_change = norm_h > 0.0 ? change / norm_h : change;
        }
        if (change <= SP_RICCATI_TOLERANCE * norm_h) {
            sp_copy(n, n, ws->H, n, X, n);
            return SP_OK;
        }
        /* G += A (V2 A');  A <- A V1. */
        sp_gemm(0, 1, n, n, n, 1.0, ws->RHS + n, n2, Ak, n, 0.0, ws->T, n);
        sp_gemm(0, 0, n, n, n, 1.0, Ak, n, ws->T, n, 1.0, ws->G, n);
        sp_symmetrize(n, ws->G, n);
        sp_gemm(0, 0, n, n, n, 1.0, Ak, n, ws->RHS, n2, 0.0, Anew, n);
        {
            double *swap = Ak;
            Ak = Anew;
            Anew = swap;
        }
    }
    if (info != NULL && !isfinite(change)) {
        info->relative_change = change;
    }
    return SP_ERROR_RICCATI_NOT_CONVERGED;
}
