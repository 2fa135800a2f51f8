/* The numerical core of the native FMUs, in one include.
 *
 * C99, libc and libm only, no global mutable state: every object is a struct the caller owns
 * (the FMI instance), every buffer comes from the caller's sp_allocator at design or
 * initialization, and the step functions allocate nothing. Every fallible function returns an
 * sp_status (sp_status_message turns it into text; sp_format_error adds the parameter and value).
 *
 * The modules mirror the Python core, function for function (native/mirror.toml lists each C function,
 * the Python it mirrors and the tests that pin the two; the table below is written from it):
 * <mirror table, written from native/mirror.toml by python native/mirror.py>
 *   sp_errors      common.errors.steps_of, common.errors.real_number,
 *                  common.errors.check_positive, common.errors.check_nonnegative
 *   sp_vehicle     core.vehicle.QuarterCar, core.vehicle.QuarterCar.body_acceleration_row,
 *                  core.vehicle.QuarterCar.matrices
 *   sp_cost        core.cost.CostWeights, core.cost.cost_matrices
 *   sp_discretize  core.discretize.precise_integration, core.discretize._extra_doublings,
 *                  core.discretize.discretize
 *   sp_augment     core.augment.augment, core.augment.AugmentedSystem.dimension,
 *                  core.augment.AugmentedSystem.channels, core.augment.AugmentedSystem.road_index
 *   sp_riccati     scipy.linalg.solve_discrete_are
 *   sp_lqg         core.lqg.lqg_gains, core.lqg.performance_index, core.lqg.design,
 *                  core.lqg.design_lqg, core.scenario.Scenario
 *   sp_structured  core.structured_design.control, core.structured_design.filter_covariance,
 *                  core.structured_design.road_variances, core.structured_design.predictor_gain
 *   sp_controller  core.lqg.predictor_gain, core.controller.predict_step,
 *                  core.controller.one_matrix_step, core.controller.PreviewController,
 *                  core.controller.PreviewController.reset,
 *                  core.controller.PreviewController.step,
 *                  core.controller.PreviewController.estimate,
 *                  core.controller.PreviewController.get_state,
 *                  core.controller.PreviewController.set_state
 *   sp_noise       core.noise.philox4x64, core.noise.uniform_of_bits, core.noise.normal_of_bits,
 *                  core.noise.portable_log, core.noise.Stream, core.noise.Stream.bits,
 *                  core.noise.Stream.normal
 *   sp_plant       core.plant.QuarterCarPlant, core.plant.QuarterCarPlant.reset,
 *                  core.plant.QuarterCarPlant.force, core.plant.QuarterCarPlant.outputs,
 *                  core.plant.QuarterCarPlant.step
 *   sp_road        core.road.road_rate_intensity, core.road.roughness_of_class,
 *                  core.road.BumpRoad.height_at, core.road.MeasuredRoad.height_at,
 *                  core.road.MeasuredRoad, core.road.BumpRoad, core.road.RoadWithLookahead,
 *                  core.road.RandomRoad, core.road.RoadWithLookahead.reset,
 *                  core.road.RoadWithLookahead.outputs, core.road.RoadWithLookahead.step
 *   sp_linalg      numpy.matmul, numpy.dot, scipy.linalg.lu_factor, scipy.linalg.lu_solve,
 *                  scipy.linalg.cho_factor, scipy.linalg.cho_solve, scipy.linalg.solve_triangular,
 *                  numpy.linalg.norm, numpy.isfinite, numpy.copy, numpy.transpose, numpy.zeros,
 *                  numpy.eye
 *   sp_alloc       (no Python counterpart)
 * </mirror table>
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
