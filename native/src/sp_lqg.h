/* Delay-aware stochastic optimal preview LQG design (mirrors lqg.py; eqs. 43-51).
 *
 * u(k) = -Kc xh(k) with the one-step Kalman predictor
 * xh(k+1) = Fa xh + Ga u + Ke (ya - Ca xh - Dy u), xh(0) = 0.
 * sp_design_create is lqg.design(): discretize, augment, both DAREs, the gains and J, all at once
 * (what the native FMUs do at fmi2ExitInitializationMode). Its scratch is allocated and released
 * inside; the sp_design it fills owns its arrays until sp_design_free.
 *
 * Two methods give the same design (lqg.METHODS): SP_METHOD_STRUCTURED (the default) solves the
 * car's 4 x 4 DAREs and the recursions along the command and road chains (sp_structured,
 * structured_design.control / .filter_covariance / .predictor_gain), O(l^3 + (4 + l)(Np + 1)) plus
 * O(n^2) to write out Pc and Pe; SP_METHOD_DENSE solves both n x n DAREs (sp_lqg_gains), O(n^3), the
 * reference it is tested against. When a 4 x 4 DARE cannot be solved in floating point the
 * structured design solves the dense ones instead (lqg._gains does the same); sp_design.method says
 * which was used.
 */
#ifndef SP_LQG_H
#define SP_LQG_H

#include <stddef.h>

#include "sp_alloc.h"
#include "sp_augment.h"
#include "sp_cost.h"
#include "sp_discretize.h"
#include "sp_errors.h"
#include "sp_riccati.h"
#include "sp_vehicle.h"

/* The design-relevant parts of a scenario (lqg.design_key), SI units. */
typedef struct sp_design_inputs {
    sp_quarter_car car;
    sp_cost_weights weights;
    double sample_time;          /* Ts (s) */
    int delay_steps;             /* l the design assumes */
    int preview_steps;           /* Np */
    int lookahead;               /* 1: with the look-ahead sensor; 0: without (Np must be 0) */
    double roughness;            /* Gd(n0) (m^3) the design assumes */
    double speed;                /* v (m/s) */
    double sensor_intensity[2];  /* Rv: suspension travel (m^2 s), body acceleration (m^2/s^3) */
    double preview_intensity;    /* R_eta (m^2/s) */
} sp_design_inputs;

/* How the design's DAREs are solved (lqg.METHODS), and how a controller steps (sp_controller). */
typedef enum sp_method {
    SP_METHOD_STRUCTURED = 0,    /* the structure: 4 x 4 DAREs and chain recursions; ring-buffer step */
    SP_METHOD_DENSE = 1          /* the n x n DAREs; the one-matrix step W */
} sp_method;

/* A designed controller. */
typedef struct sp_design {
    sp_design_inputs inputs;
    sp_discretization disc;
    sp_augmented_system system;
    double *Kc;                  /* n: state-feedback gain (N per state unit) */
    double *Ke;                  /* n x m: predictor gain */
    double *Pc;                  /* n x n: control DARE solution */
    double *Pe;                  /* n x n: filter DARE solution */
    double performance_index;    /* J of eq. 51 (cost units per second) */
    double road_intensity;       /* Rw (m^2/s) */
    sp_riccati_info control_riccati, filter_riccati; /* of the 4 x 4 DAREs when structured */
    sp_method method;            /* how the DAREs were solved */
    void *block_;
} sp_design;

/* Scratch of sp_lqg_gains for a system of dimension n with m channels. */
typedef struct sp_lqg_workspace {
    size_t n, m;
    sp_dare_workspace dare;
    double *FaT, *CaT, *W, *PeCt, *T, *S, *PcGa, *R;
    void *block_;
} sp_lqg_workspace;

/* What the numerics need (see each module): finite values, positive masses, Ts, noise intensities
 * and force weight, nonnegative weights, roughness and speed, l and Np in 0..SP_MAX_STEPS,
 * lookahead 0 or 1 with Np = 0 when 0. */
sp_status sp_check_design_inputs(const sp_design_inputs *inputs, sp_error *error);

sp_status sp_lqg_workspace_create(size_t n, size_t m, const sp_allocator *allocator, sp_lqg_workspace *out);
void sp_lqg_workspace_free(sp_lqg_workspace *workspace, const sp_allocator *allocator);

/* Solve both DAREs of a system: Kc (n), Ke (n x m), Pc, Pe (n x n). Control (eqs. 44-45, with
 * the cross term Na when l = 0) and filter in one-step predictor form (eqs. 47-48):
 *   Pc = DARE(Fa, Ga, Qa, Ra, S = Na if l = 0),  Kc = (Ga'Pc Fa + Na') / (Ra + Ga'Pc Ga),
 *   Pe = DARE(Fa', Ca', Wa e e', Va),            Ke = Fa Pe Ca' (Ca Pe Ca' + Va)^-1.
 * control and filter (may be NULL) receive the iteration counts; error names the equation. */
sp_status sp_lqg_gains(const sp_augmented_system *system, double *Kc, double *Ke, double *Pc, double *Pe,
                       sp_lqg_workspace *workspace, sp_riccati_info *control, sp_riccati_info *filter,
                       sp_error *error);

/* J of eq. 51: (1/Ts) {tr(Pc Wa) + tr(Pe Kc'(Ga'Pc Ga + Ra) Kc)} (cost units per second). */
double sp_performance_index(const sp_augmented_system *system, const double *Kc, const double *Pc,
                            const double *Pe);

/* Design the delay-aware preview LQG for inputs (lqg.design), structured. On failure out is left empty. */
sp_status sp_design_create(const sp_design_inputs *inputs, const sp_allocator *allocator, sp_design *out,
                           sp_error *error);

/* The same by method (lqg.design_lqg(..., method=)): SP_METHOD_DENSE always solves the n x n DAREs;
 * SP_METHOD_STRUCTURED solves them only when a 4 x 4 one fails. */
sp_status sp_design_create_with(const sp_design_inputs *inputs, sp_method method, const sp_allocator *allocator,
                                sp_design *out, sp_error *error);

/* Release what sp_design_create allocated (safe on a zeroed struct). */
void sp_design_free(sp_design *design, const sp_allocator *allocator);

#endif
