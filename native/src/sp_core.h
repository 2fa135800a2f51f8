/* The numerical core of the native FMUs, in one include.
 *
 * C99, libc and libm only, no global mutable state: every object is a struct the caller owns
 * (the FMI instance), every buffer comes from the caller's sp_allocator at design or
 * initialization, and the step functions allocate nothing. Every fallible function returns an
 * sp_status (sp_status_message turns it into text; sp_format_error adds the parameter and value).
 *
 * The modules mirror the Python core, function for function:
 *   sp_errors      errors.py       check_positive, check_nonnegative, steps_of
 *   sp_vehicle     vehicle.py      QuarterCar.body_acceleration_row, .matrices
 *   sp_cost        cost.py         cost_matrices
 *   sp_discretize  discretize.py   precise_integration, _extra_doublings, discretize
 *   sp_augment     augment.py      augment (and the controller without a look-ahead sensor)
 *   sp_riccati     scipy.linalg.solve_discrete_are, by structure-preserving doubling
 *   sp_lqg         lqg.py          lqg_gains, performance_index, design (sp_design_create)
 *   sp_structured  structured_design.py  control, filter_covariance, road_variances, predictor_gain
 *   sp_controller  controller.py   one_matrix_step, predict_step, PreviewController
 *   sp_noise       noise.py        generator (xoshiro256**, its own streams)
 *   sp_plant       plant.py        QuarterCarPlant
 *   sp_road        road.py         road_rate_intensity, roughness_of_class, BumpRoad, MeasuredRoad,
 *                                  RandomRoad, RoadWithLookahead
 *   sp_linalg      the numpy / scipy.linalg operations they need
 */
#ifndef SP_CORE_H
#define SP_CORE_H

#include "sp_alloc.h"
#include "sp_augment.h"
#include "sp_controller.h"
#include "sp_cost.h"
#include "sp_discretize.h"
#include "sp_errors.h"
#include "sp_linalg.h"
#include "sp_lqg.h"
#include "sp_noise.h"
#include "sp_plant.h"
#include "sp_riccati.h"
#include "sp_road.h"
#include "sp_structured.h"
#include "sp_vehicle.h"

#endif
