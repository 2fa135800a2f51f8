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
 *   sp_errors      errors.steps_of, errors.real_number, errors.check_positive,
 *                  errors.check_nonnegative
 *   sp_vehicle     vehicle.QuarterCar, vehicle.QuarterCar.body_acceleration_row,
 *                  vehicle.QuarterCar.matrices
 *   sp_cost        cost.CostWeights, cost.cost_matrices
 *   sp_discretize  discretize.precise_integration, discretize._extra_doublings,
 *                  discretize.discretize
 *   sp_augment     augment.augment, augment.AugmentedSystem.dimension,
 *                  augment.AugmentedSystem.channels, augment.AugmentedSystem.road_index
 *   sp_riccati     scipy.linalg.solve_discrete_are
 *   sp_lqg         lqg.lqg_gains, lqg.performance_index, lqg.design, lqg.design_lqg,
 *                  lqg.design_key, scenario.Scenario
 *   sp_structured  structured_design.control, structured_design.filter_covariance,
 *                  structured_design.road_variances, structured_design.predictor_gain
 *   sp_controller  lqg.predictor_gain, controller.predict_step, controller.one_matrix_step,
 *                  controller.PreviewController, controller.PreviewController.reset,
 *                  controller.PreviewController.step, controller.PreviewController.estimate,
 *                  controller.PreviewController.get_state, controller.PreviewController.set_state
 *   sp_noise       noise.philox4x64, noise.sample_bits, noise.uniform_of_bits,
 *                  noise.normal_of_bits, noise.portable_log, noise.Stream, noise.Stream.bits,
 *                  noise.Stream.normal
 *   sp_plant       plant.QuarterCarPlant, plant.QuarterCarPlant.reset,
 *                  plant.QuarterCarPlant.force, plant.QuarterCarPlant.outputs,
 *                  plant.QuarterCarPlant.step
 *   sp_road        road.road_rate_intensity, road.roughness_of_class, road.BumpRoad.height_at,
 *                  road.MeasuredRoad.height_at, road.MeasuredRoad, road.BumpRoad,
 *                  road.RoadWithLookahead, road.RandomRoad, road.RoadWithLookahead.reset,
 *                  road.RoadWithLookahead.outputs, road.RoadWithLookahead.step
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
