/* The preview LQG controller as a running object: one sample per call (mirrors controller.py; the
 * controller FMU's core).
 *
 * At t_k it shows u(k) = -Kc xh(k), computed from measurements up to k-1 (no direct feedthrough).
 * sp_preview_controller_step takes ya(k) and advances the predictor (eq. 46) to xh(k+1):
 * xh(k+1) = Fa xh + Ga u + K (ya - Ca xh - Dy u) with K the predictor gain of the channels that
 * arrived (Ke for all, Design.predictor_gain of a subset otherwise; a non-finite measurement is a
 * sensor dropout, left out of that step's update). Every subset's gain is computed at creation, so
 * a step never allocates. Two ways to step give the same commands (to rounding):
 *
 * SP_METHOD_STRUCTURED (the default for a structured design): xh = [x; u(k-l) .. u(k-1);
 * w1(k) .. w1(k+Np)] kept as the car's four states and two ring buffers, the command chain and the
 * road chain; a step moves each ring's head by one (no data copied) and writes one value into each.
 * A structured gain has non-zero rows only for x and for w1(k+Np-1) (structured_design.predictor_gain;
 * the look-ahead reading updates the element it was read into), so the update is 4 x 4 plus those
 * five rows, and the next command -Kc xh(k+1) one dot product over n: O(n) per step.
 * Each ring of length L holds its L values twice, at i and i + L, so the window from its head is
 * one contiguous run of L values.
 *
 * SP_METHOD_DENSE (a dense design, or when asked): as controller.PreviewController, with every
 * measurement present the whole step is one matrix-vector product: u = -Kc xh and the innovation are
 * linear in xh, so xh(k+1) = M xh(k) + Ke ya(k) with M = Fa - Ga Kc - Ke (Ca - Dy Kc), and stacking
 * the next command gives [xh(k+1); u(k+1)] = W [xh(k); ya(k)] (controller.one_matrix_step), O(n^2);
 * a dropout steps by sp_predict_step (controller.predict_step).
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
    sp_method method;          /* how it steps */
    double *W;                 /* dense: (n + 1) x (n + m); NULL when structured */
    double *z, *spare;         /* dense: [xh; ya] buffers used in turn (n + m each) */
    double *x;                 /* structured: the car's 4 estimated states */
    double *commands;          /* structured: 2 l, u(k-l) .. u(k-1) from commands[command_head] */
    double *road;              /* structured: 2 (Np + 1), w1(k) .. w1(k+Np) from road[road_head] */
    size_t command_head, road_head;
    size_t ring_length[2];     /* the rings' lengths l and Np + 1 (dense: 0 and 0, no rings) */
    double *gains[SP_CHANNEL_SUBSETS]; /* n x popcount(mask) for 0 < mask < full; NULL otherwise */
    double *next;              /* n: scratch of the dense dropout path */
    double command;            /* u(k) = -Kc xh(k) (N) */
    double rejected_command;   /* the non-finite command of the last step refused with SP_ERROR_DIVERGED (N) */
    long step_count;
    long dropouts[SP_MAX_CHANNELS];
    void *block_;
} sp_preview_controller;

/* Predictor gain Fa Pe Cs'(Cs Pe Cs' + Vs)^-1 (n x popcount(mask), row-major) for the channels in
 * mask (Cs, Vs: the rows and block of Ca, Va of those channels; Design.predictor_gain): O(n) through
 * the structure of Pe for a structured design (sp_structured_predictor_gain), dense otherwise.
 * scratch: at least 2 n m + m m doubles. mask must be nonzero and within the design's m channels. */
sp_status sp_partial_gain(const sp_design *design, unsigned mask, double *gain, double *scratch);

/* One step of eq. 46 for one estimate, using the shift structure of Fa (controller.predict_step):
 * xh(k) -> next = xh(k+1) for command u(k), measurements y (m entries; entries outside mask are
 * ignored) and the gain of the channels in mask (n x popcount(mask); Ke for all, unused for none). */
void sp_predict_step(const sp_design *design, const double *xh, double command, const double *y, unsigned mask,
                     const double *gain, double *next);

/* W = [[M, Ke], [-Kc M, -Kc Ke]] of the dense step ((n + 1) x (n + m), row-major;
 * controller.one_matrix_step with every channel). scratch: m n doubles. */
void sp_step_matrix(const sp_design *design, double *W, double *scratch);

/* Build the controller of a design: the buffers and the partial gains, and W when it steps dense.
 * method SP_METHOD_STRUCTURED steps through the rings when the design is structured (its gains have
 * the structured rows only), else dense; SP_METHOD_DENSE always steps with W. Starts at xh(0) = 0. */
sp_status sp_preview_controller_create(sp_preview_controller *controller, const sp_design *design,
                                       sp_method method, const sp_allocator *allocator, sp_error *error);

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

/* xh(k) into out (n entries, in the order of xa). */
void sp_preview_controller_estimate(const sp_preview_controller *controller, double *out);

/* The estimate as stored (n doubles, copied bytewise so storage needs no alignment: dense xh(k);
 * structured x, then each ring's L values from index 0, not from its head) and the heads, for a
 * saved state; load puts back what save gave (the heads within 0..L-1, 0 for a ring of length 0),
 * the other fields are the caller's. */
void sp_preview_controller_save(const sp_preview_controller *controller, void *storage, size_t heads[2]);
void sp_preview_controller_load(sp_preview_controller *controller, const void *storage, const size_t heads[2]);

#endif
