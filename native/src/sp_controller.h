/* The preview LQG controller as a running object: one sample per call (mirrors controller.py; the
 * controller FMU's core).
 *
 * At t_k it shows u(k) = -Kc xh(k), computed from measurements up to k-1 (no direct feedthrough).
 * sp_preview_controller_step takes ya(k) and advances the predictor (eq. 46) to xh(k+1). With every
 * measurement present the whole step is one matrix-vector product: u = -Kc xh and the innovation
 * ya - Ca xh - Dy u are linear in xh, so xh(k+1) = M xh(k) + Ke ya(k) with
 * M = Fa - Ga Kc - Ke (Ca - Dy Kc), and the next command is -Kc xh(k+1); stacking both gives
 * [xh(k+1); u(k+1)] = W [xh(k); ya(k)]. A non-finite measurement (a sensor dropout) is left out of
 * that step's update: the gain is that of the steady-state predictor for the channels that did
 * arrive (controller._partial_gain), precomputed at creation for every subset, so a step never
 * allocates.
 */
#ifndef SP_CONTROLLER_H
#define SP_CONTROLLER_H

#include <stddef.h>

#include "sp_alloc.h"
#include "sp_errors.h"
#include "sp_lqg.h"

/* Subsets of at most 3 channels, as bit masks (bit c: channel c arrived). */
#define SP_CHANNEL_SUBSETS (1u << SP_MAX_CHANNELS)

typedef struct sp_preview_controller {
    const sp_design *design;   /* must outlive the controller */
    size_t n, m;
    double *W;                 /* (n + 1) x (n + m) */
    double *z, *spare;         /* [xh; ya] buffers used in turn (n + m each) */
    double *gains[SP_CHANNEL_SUBSETS]; /* n x popcount(mask) for 0 < mask < full; NULL otherwise */
    double *next;              /* n: scratch of the dropout path */
    double command;            /* u(k) = -Kc xh(k) (N) */
    double rejected_command;   /* the non-finite command of the last step refused with SP_ERROR_DIVERGED (N) */
    long step_count;
    long dropouts[SP_MAX_CHANNELS];
    void *block_;
} sp_preview_controller;

/* Predictor gain Fa Pe Cs'(Cs Pe Cs' + Vs)^-1 (n x popcount(mask), row-major) for the channels in
 * mask (Cs, Vs: the rows and block of Ca, Va of those channels). scratch: at least
 * 2 n m + m m doubles. mask must be nonzero and within the design's m channels. */
sp_status sp_partial_gain(const sp_design *design, unsigned mask, double *gain, double *scratch);

/* One step of eq. 46 for one estimate, using the shift structure of Fa (controller.predict_step):
 * xh(k) -> next = xh(k+1) for command u(k), measurements y (m entries; entries outside mask are
 * ignored) and the gain of the channels in mask (n x popcount(mask); Ke for all, unused for none). */
void sp_predict_step(const sp_design *design, const double *xh, double command, const double *y, unsigned mask,
                     const double *gain, double *next);

/* Build the controller of a design: W, the buffers and the partial gains. Starts at xh(0) = 0. */
sp_status sp_preview_controller_create(sp_preview_controller *controller, const sp_design *design,
                                       const sp_allocator *allocator, sp_error *error);

void sp_preview_controller_free(sp_preview_controller *controller, const sp_allocator *allocator);

/* Back to the start: xh(0) = 0, u = 0, no dropouts counted. */
void sp_preview_controller_reset(sp_preview_controller *controller);

/* Take ya(k) (m entries: suspension travel m, body acceleration m/s^2(, look-ahead m/s)) and
 * advance to k+1; controller->command is then u(k+1) (N). *dropped (may be NULL) receives the mask
 * of the channels left out this step (non-finite values), usually 0. Allocates nothing.
 * SP_ERROR_DIVERGED if the new command (or, on the dropout path, the new estimate) would not be
 * finite: the controller is left as it was, the would-be command in rejected_command
 * (controller.PreviewController.step raises EstimateError there). */
sp_status sp_preview_controller_step(sp_preview_controller *controller, const double *y, unsigned *dropped);

/* xh(k) (n entries, read-only view). */
const double *sp_preview_controller_estimate(const sp_preview_controller *controller);

#endif
