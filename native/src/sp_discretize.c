#include "sp_discretize.h"

#include <math.h>

#define N4 SP_NX
#define NN (SP_NX * SP_NX)

/* C = A B and C = A' B for 4 x 4 matrices; C must not alias A or B. */
static void mul(const double *A, const double *B, double *C)
{
    int i, j, p;
    for (i = 0; i < N4; ++i) {
        for (j = 0; j < N4; ++j) {
            double s = 0.0;
            for (p = 0; p < N4; ++p) {
                s += A[i * N4 + p] * B[p * N4 + j];
            }
            C[i * N4 + j] = s;
        }
    }
}

static void mul_tn(const double *A, const double *B, double *C)
{
    int i, j, p;
    for (i = 0; i < N4; ++i) {
        for (j = 0; j < N4; ++j) {
            double s = 0.0;
            for (p = 0; p < N4; ++p) {
                s += A[p * N4 + i] * B[p * N4 + j];
            }
            C[i * N4 + j] = s;
        }
    }
}

/* y = A x for a 4 x 4 A. */
static void mul_vec(const double *A, const double *x, double *y)
{
    int i, p;
    for (i = 0; i < N4; ++i) {
        double s = 0.0;
        for (p = 0; p < N4; ++p) {
            s += A[i * N4 + p] * x[p];
        }
        y[i] = s;
    }
}

/* y = A' x for a 4 x 4 A. */
static void mul_tvec(const double *A, const double *x, double *y)
{
    int i, p;
    for (i = 0; i < N4; ++i) {
        double s = 0.0;
        for (p = 0; p < N4; ++p) {
            s += A[p * N4 + i] * x[p];
        }
        y[i] = s;
    }
}

/* 0.5 (A + A') in place, as numpy's 0.5 * (A + A.T). */
static void symmetrize(double *A)
{
    int i, j;
    for (i = 0; i < N4; ++i) {
        for (j = i + 1; j < N4; ++j) {
            const double s = 0.5 * (A[i * N4 + j] + A[j * N4 + i]);
            A[i * N4 + j] = s;
            A[j * N4 + i] = s;
        }
    }
}

int sp_extra_doublings(const double A[SP_NX * SP_NX], double tau)
{
    double largest = 0.0, norm;
    int i, j;
    for (j = 0; j < N4; ++j) {
        double sum = 0.0;
        for (i = 0; i < N4; ++i) {
            sum += fabs(A[i * N4 + j]);
        }
        largest = fmax(largest, sum);
    }
    norm = largest * tau;
    if (!(norm > 0.1)) {
        return 0;
    }
    return (int)ceil(log2(norm / 0.1));
}

void sp_precise_integration(const double A[SP_NX * SP_NX], const double Q[SP_NX * SP_NX], double sample_time,
                            int doublings, double Ta[SP_NX * SP_NX], double G1[SP_NX * SP_NX],
                            double Z[SP_NX * SP_NX], double Q1[SP_NX * SP_NX], double W12[SP_NX * SP_NX],
                            double W22[SP_NX * SP_NX])
{
    double Fn[NN], M[NN], P[NN], S[NN], T1[NN], T2[NN], T3[NN], T4[NN];
    double tau = sample_time / ldexp(1.0, doublings);
    double power = 1.0, t;
    int order, i, j, d;

    doublings += sp_extra_doublings(A, tau);
    tau = sample_time / ldexp(1.0, doublings);

    /* Taylor coefficients of F(s) = sum Fn s^n and of the integrands (derivatives in brackets):
     *   M(s) = F'QF, M' = A'M + MA;   P(s) = F'QG1, P' = A'P + M;   S(s) = G1'QG1, S' = P + P'. */
    for (i = 0; i < NN; ++i) {
        Ta[i] = G1[i] = Z[i] = Q1[i] = W12[i] = W22[i] = 0.0;
        Fn[i] = (i % (N4 + 1) == 0) ? 1.0 : 0.0;
        M[i] = Q[i];
        P[i] = S[i] = 0.0;
    }
    for (order = 0; order <= SP_TAYLOR_ORDER; ++order) {
        /* int_0^tau c s^n ds = c tau^(n+1) / (n+1); G1 = int F, Z = int G1. */
        const double g = power * tau / (double)(order + 1);
        const double z = power * tau * tau / (double)((order + 1) * (order + 2));
        const double k = (double)(order + 1);
        for (i = 0; i < NN; ++i) {
            if (order) {
                Ta[i] += Fn[i] * power;
            }
            G1[i] += Fn[i] * g;
            Z[i] += Fn[i] * z;
            Q1[i] += M[i] * g;
            W12[i] += P[i] * g;
            W22[i] += S[i] * g;
        }
        mul(A, Fn, T1);                      /* Fn = A Fn / k */
        for (i = 0; i < NN; ++i) {
            Fn[i] = T1[i] / k;
        }
        for (i = 0; i < N4; ++i) {           /* S = (P + P') / k, with the previous term's P */
            for (j = 0; j < N4; ++j) {
                S[i * N4 + j] = (P[i * N4 + j] + P[j * N4 + i]) / k;
            }
        }
        mul_tn(A, P, T1);                    /* P = (A'P + M) / k, with the previous term's M */
        for (i = 0; i < NN; ++i) {
            P[i] = (T1[i] + M[i]) / k;
        }
        mul_tn(A, M, T1);                    /* M = (A'M + MA) / k */
        mul(M, A, T2);
        for (i = 0; i < NN; ++i) {
            M[i] = (T1[i] + T2[i]) / k;
        }
        power *= tau;
    }

    t = tau;
    for (d = 0; d < doublings; ++d) {
        /* eqs. 34-39 with F = I + Ta, every right-hand side evaluated at t before the update. */
        double TaG1[NN], Q1G1[NN], TtQ1[NN];
        mul(Ta, G1, TaG1);
        mul(Q1, G1, Q1G1);
        /* W22 = 2 W22 + W12'G1 + G1'W12 + G1'Q1G1 */
        mul_tn(W12, G1, T1);
        mul_tn(G1, W12, T2);
        mul_tn(G1, Q1G1, T3);
        for (i = 0; i < NN; ++i) {
            W22[i] = 2.0 * W22[i] + T1[i] + T2[i] + T3[i];
        }
        /* W12 = 2 W12 + Ta'W12 + Q1G1 + Ta'Q1G1 */
        mul_tn(Ta, W12, T1);
        mul_tn(Ta, Q1G1, T2);
        for (i = 0; i < NN; ++i) {
            W12[i] = 2.0 * W12[i] + T1[i] + Q1G1[i] + T2[i];
        }
        /* Q1 = 2 Q1 + Ta'Q1 + Q1 Ta + Ta'Q1 Ta */
        mul_tn(Ta, Q1, TtQ1);
        mul(Q1, Ta, T1);
        mul(TtQ1, Ta, T2);
        for (i = 0; i < NN; ++i) {
            Q1[i] = 2.0 * Q1[i] + TtQ1[i] + T1[i] + T2[i];
        }
        /* Z = 2 Z + Z Ta + G1 t */
        mul(Z, Ta, T1);
        for (i = 0; i < NN; ++i) {
            Z[i] = 2.0 * Z[i] + T1[i] + G1[i] * t;
        }
        /* G1 = 2 G1 + Ta G1;  Ta = 2 Ta + Ta Ta */
        mul(Ta, Ta, T4);
        for (i = 0; i < NN; ++i) {
            G1[i] = 2.0 * G1[i] + TaG1[i];
            Ta[i] = 2.0 * Ta[i] + T4[i];
        }
        t *= 2.0;
    }
    symmetrize(Q1);
    symmetrize(W22);
}

sp_status sp_discretize(const sp_quarter_car *car, const sp_cost_weights *weights, double sample_time,
                        int doublings, sp_discretization *out, sp_error *error)
{
    double A[NN], B[N4], E[N4], C[2 * N4], D[2], Q[NN], N[N4], R21, R22;
    double Ta[NN], W12[NN], W22[NN], v[N4], w[N4], B2[N4];
    sp_status status;
    int i;

    if (out == NULL) {
        return sp_fail(error, SP_ERROR_NULL_ARGUMENT, "discretization", 0.0);
    }
    if ((status = sp_check_quarter_car(car, error)) != SP_OK ||
        (status = sp_check_cost_weights(weights, error)) != SP_OK ||
        (status = sp_check_positive("sample_time", sample_time, error)) != SP_OK) {
        return status;
    }
    if (doublings < 0 || doublings > 60) {
        return sp_fail(error, SP_ERROR_SIZE, "doublings", (double)doublings);
    }
    sp_car_matrices(car, A, B, E, C, D);
    sp_cost_matrices(car, weights, Q, N, &R21, &R22);
    sp_precise_integration(A, Q, sample_time, doublings, Ta, out->G1, out->Z, out->Q1, W12, W22);
    for (i = 0; i < NN; ++i) {
        out->F[i] = ((i % (N4 + 1) == 0) ? 1.0 : 0.0) + Ta[i];
    }
    mul_vec(out->G1, B, out->G);
    mul_vec(out->G1, E, out->H);
    /* Q12 = W12 B + G1'N */
    mul_vec(W12, B, v);
    mul_tvec(out->G1, N, w);
    for (i = 0; i < N4; ++i) {
        out->Q12[i] = v[i] + w[i];
    }
    /* Q21 = (B'W22) B + ((2B)'Z') N + R21 Ts, in numpy's evaluation order. */
    mul_tvec(W22, B, v);
    for (i = 0; i < N4; ++i) {
        B2[i] = 2.0 * B[i];
    }
    mul_vec(out->Z, B2, w);
    {
        double a = 0.0, b = 0.0;
        for (i = 0; i < N4; ++i) {
            a += v[i] * B[i];
        }
        for (i = 0; i < N4; ++i) {
            b += w[i] * N[i];
        }
        out->Q21 = a + b + R21 * sample_time;
    }
    out->Q22 = R22 * sample_time;
    out->sample_time = sample_time;
    return SP_OK;
}
