/* The augmented system of eqs. 40-42: delay and preview folded into a standard LQG problem
 * (mirrors augment.py).
 *
 * xa(k) = [x(k); u(k-l) ... u(k-1); w1(k) ... w1(k+Np)], dimension n = 4 + l + Np + 1:
 *     xa(k+1) = Fa xa(k) + Ga u(k) + wa(k),     ya(k) = Ca xa(k) + Dy u(k) + va(k)
 * with ya = [y; yw], yw(k) = w1(k+Np) + eta. The force in effect on [t_k, t_k+1] is u(k-l). For
 * l = 0 there is no command block, the input acts at once, the cross weight Na carries Q12 and Dy
 * the direct term D u(k) of the body-acceleration sensor (Dy = 0 for l > 0).
 *
 * lookahead = 0 is the controller without a look-ahead sensor (METHOD.md): Np must be 0, the
 * look-ahead row is removed from Ca, Dy and Va (m = 2 measured channels), and w1(k) stays in xa as
 * an unmeasured state driven by Wa.
 */
#ifndef SP_AUGMENT_H
#define SP_AUGMENT_H

#include <stddef.h>

#include "sp_alloc.h"
#include "sp_discretize.h"
#include "sp_errors.h"

/* Channels of ya: suspension travel, body acceleration, look-ahead. */
#define SP_MAX_CHANNELS 3

typedef struct sp_augmented_system {
    size_t n;             /* dimension 4 + l + Np + 1 */
    size_t m;             /* measured channels: 3 with the look-ahead sensor, 2 without */
    int delay_steps;      /* l */
    int preview_steps;    /* Np */
    int lookahead;        /* 1: yw measured; 0: no look-ahead sensor */
    double sample_time;   /* Ts (s) */
    double *Fa;           /* n x n state transition */
    double *Ga;           /* n, command input */
    double *Ca;           /* m x n outputs [suspension travel, body acceleration(, look-ahead)] */
    double *Dy;           /* m, direct term of the command */
    double Wa;            /* variance (m^2/s^2) of the newest preview element, Rw/Ts (eq. 49) */
    double *Va;           /* m x m measurement noise covariance diag(Rv(, R_eta))/Ts (eq. 50) */
    double *Qa;           /* n x n per-step cost xa'Qa xa + 2 xa'Na u + Ra u^2 */
    double Ra;
    double *Na;           /* n */
    double *force_row;    /* n: the force in effect is u(k-l) = force_row xa + force_direct u */
    double force_direct;
    void *block_;         /* the one allocation all arrays live in */
} sp_augmented_system;

/* n = 4 + l + Np + 1. */
size_t sp_augmented_dimension(int delay_steps, int preview_steps);

/* The number of channels in a mask of channels (bit c: channel c of ya). */
size_t sp_channel_count(unsigned mask);

/* Index of w1(k) in xa (4 + l); the preview block runs from here to the end. */
size_t sp_road_index(const sp_augmented_system *system);

/* Build the augmented system of a discretization.
 *   road_intensity      Rw (m^2/s), >= 0
 *   sensor_intensity    Rv diagonal: suspension travel (m^2 s), body acceleration (m^2/s^3), > 0
 *   preview_intensity   R_eta (m^2/s), > 0 (not used when lookahead = 0)
 *   body_acceleration_row  ca of zs'' = ca x + u/ms;  sprung_mass  ms (kg), > 0
 * Allocates through allocator; release with sp_augmented_system_free. */
sp_status sp_augment(const sp_discretization *disc, int delay_steps, int preview_steps, int lookahead,
                     double road_intensity, const double sensor_intensity[2], double preview_intensity,
                     const double body_acceleration_row[SP_NX], double sprung_mass,
                     const sp_allocator *allocator, sp_augmented_system *out, sp_error *error);

/* Release the arrays of a system built by sp_augment (safe on a zeroed struct). */
void sp_augmented_system_free(sp_augmented_system *system, const sp_allocator *allocator);

#endif
