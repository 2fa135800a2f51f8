/* The controller FMU's model: the whole design in C at initialization (sp_design_create_with:
 * discretization, augmentation, both Riccati equations through the structure, Kc, Ke, J of eq. 51),
 * then one sp_preview_controller_step per communication step (the ring-buffer step, O(n), with the
 * precomputed gain of the channels that arrived when a measurement is not finite).
 * SP_CONTROLLER_METHOD (SP_METHOD_STRUCTURED unless defined at compile time) selects the design and
 * the step; -DSP_CONTROLLER_METHOD=SP_METHOD_DENSE builds the dense reference (n x n DAREs, the
 * one-matrix step W), which the benchmarks compare against.
 *
 * At t_k it shows control_command = u(k) = -Kc xh(k), from measurements up to k-1, and the
 * performance index J of the design (fixed after initialization).
 */
#include <math.h>
#include <string.h>

#include "fmu_config.h"
#include "fmu_models.h"

#ifndef SP_CONTROLLER_METHOD
#define SP_CONTROLLER_METHOD SP_METHOD_STRUCTURED
#endif

typedef struct controller_model {
    sp_design design;
    sp_preview_controller controller;
    double sample_time;
    double range[SP_MAX_CHANNELS]; /* controller.measurement_range.*: a reading beyond it is a dropout */
    unsigned warned; /* channels whose first dropout was logged */
} controller_model;

static const unsigned CHANNEL_VRS[SP_MAX_CHANNELS] = {VR_MEASURED_SUSPENSION_TRAVEL, VR_MEASURED_BODY_ACCELERATION,
                                                      VR_PREVIEW_MEASUREMENT};
static const char *const CHANNEL_NAMES[SP_MAX_CHANNELS] = {"measured_suspension_travel",
                                                           "measured_body_acceleration", "preview_measurement"};
static const unsigned RANGE_VRS[SP_MAX_CHANNELS] = {VR_CONTROLLER_MEASUREMENT_RANGE_SUSPENSION_TRAVEL,
                                                    VR_CONTROLLER_MEASUREMENT_RANGE_BODY_ACCELERATION,
                                                    VR_CONTROLLER_MEASUREMENT_RANGE_PREVIEW};
static const char *const RANGE_KEYS[SP_MAX_CHANNELS] = {"controller.measurement_range.suspension_travel",
                                                        "controller.measurement_range.body_acceleration",
                                                        "controller.measurement_range.preview"};

static void destroy(const sp_allocator *allocator, void *model)
{
    controller_model *m = (controller_model *)model;
    sp_preview_controller_free(&m->controller, allocator);
    sp_design_free(&m->design, allocator);
    sp_release(allocator, m);
}

static fmu_model_status create(const sp_allocator *allocator, const fmu_value *v, const char *resource_dir,
                               void **model, fmu_text *message)
{
    sp_design_inputs in;
    sp_error error = {SP_OK, NULL, 0.0};
    controller_model *m;
    long l = 0, Np = 0;
    const double ts = v[VR_CONTROLLER_SAMPLE_TIME].real;
    (void)resource_dir;
    fmu_steps_of("controller.delay", v[VR_CONTROLLER_DELAY].real, ts, &l, message);
    fmu_steps_of("controller.preview", v[VR_CONTROLLER_PREVIEW].real, ts, &Np, message);
    if (!v[VR_CONTROLLER_LOOKAHEAD].boolean && v[VR_CONTROLLER_PREVIEW].real != 0.0) {  /* as ControllerSettings */
        fmu_text_clear(message);
        fmu_text_append(message, "controller.preview must be 0 when controller.lookahead = false (no look-ahead "
                                 "sensor), got ");
        fmu_text_append_real(message, v[VR_CONTROLLER_PREVIEW].real);
        fmu_text_append(message, " s");
        return FMU_MODEL_FAILED;
    }
    if (5 + l + Np > FMU_MAX_AUGMENTED_DIMENSION) {
        fmu_text_clear(message);
        fmu_text_append(message, "controller.delay + controller.preview = ");
        fmu_text_append_real(message, v[VR_CONTROLLER_DELAY].real);
        fmu_text_append(message, " s + ");
        fmu_text_append_real(message, v[VR_CONTROLLER_PREVIEW].real);
        fmu_text_append(message, " s (");
        fmu_text_append_integer(message, l);
        fmu_text_append(message, " + ");
        fmu_text_append_integer(message, Np);
        fmu_text_append(message, " samples of ");
        fmu_text_append_real(message, ts);
        fmu_text_append(message, " s) make an augmented state of ");
        fmu_text_append_integer(message, 5 + l + Np);
        fmu_text_append(message, ", over the limit of ");
        fmu_text_append_integer(message, FMU_MAX_AUGMENTED_DIMENSION);
        return FMU_MODEL_FAILED;
    }
    {
        const sp_quarter_car car = FMU_QUARTER_CAR(v);
        in.car = car;
    }
    in.weights.body_acceleration = v[VR_CONTROLLER_WEIGHTS_BODY_ACCELERATION].real;
    in.weights.suspension_travel = v[VR_CONTROLLER_WEIGHTS_SUSPENSION_TRAVEL].real;
    in.weights.tire_deflection = v[VR_CONTROLLER_WEIGHTS_TIRE_DEFLECTION].real;
    in.weights.control_force = v[VR_CONTROLLER_WEIGHTS_CONTROL_FORCE].real;
    in.sample_time = ts;
    in.delay_steps = (int)l;
    in.preview_steps = (int)Np;
    in.lookahead = v[VR_CONTROLLER_LOOKAHEAD].boolean ? 1 : 0;
    in.speed = v[VR_ROAD_SPEED].real;
    in.roughness = v[VR_ROAD_ROUGHNESS].real;
    if (in.roughness == 0.0 &&  /* unset: the class value */
        sp_roughness_of_class(v[VR_ROAD_ISO_CLASS].string[0], &in.roughness, &error) != SP_OK) {
        fmu_append_core_error(message, &error);
        return FMU_MODEL_FAILED;
    }
    in.sensor_intensity[0] = v[VR_NOISE_SUSPENSION_TRAVEL].real;
    in.sensor_intensity[1] = v[VR_NOISE_BODY_ACCELERATION].real;
    in.preview_intensity = v[VR_NOISE_PREVIEW].real;
    m = (controller_model *)sp_allocate_bytes(allocator, sizeof *m);
    if (m == NULL) {
        fmu_text_append(message, "out of memory");
        return FMU_MODEL_FAILED;
    }
    if (sp_design_create_with(&in, SP_CONTROLLER_METHOD, allocator, &m->design, &error) != SP_OK ||
        sp_preview_controller_create(&m->controller, &m->design, SP_CONTROLLER_METHOD, allocator, &error) != SP_OK) {
        fmu_text_clear(message);
        fmu_text_append(message, "the design failed: ");
        fmu_append_core_error(message, &error);
        destroy(allocator, m);
        return FMU_MODEL_FAILED;
    }
    m->sample_time = ts;
    {
        size_t c;
        for (c = 0; c < SP_MAX_CHANNELS; ++c) {
            m->range[c] = v[RANGE_VRS[c]].real;
        }
    }
    m->warned = 0;
    *model = m;
    return FMU_MODEL_OK;
}

static void outputs(void *model, fmu_value *v)
{
    const controller_model *m = (const controller_model *)model;
    long dropped = 0;
    size_t c;
    for (c = 0; c < SP_MAX_CHANNELS; ++c) {
        dropped += m->controller.dropouts[c];
    }
    v[VR_CONTROL_COMMAND].real = m->controller.command;
    v[VR_DROPPED_MEASUREMENTS].integer = (int)dropped;
    v[VR_PERFORMANCE_INDEX].real = m->design.performance_index;
}

static fmu_model_status step(void *model, const fmu_value *v, fmu_text *message)
{
    controller_model *m = (controller_model *)model;
    double y[SP_MAX_CHANNELS], reading[SP_MAX_CHANNELS];
    unsigned dropped = 0, first;
    size_t c;
    const double time = (double)m->controller.step_count * m->sample_time;
    for (c = 0; c < SP_MAX_CHANNELS; ++c) {  /* a measurement only if |y| <= its range: NaN, inf and beyond drop */
        reading[c] = v[CHANNEL_VRS[c]].real;
        y[c] = fabs(reading[c]) <= m->range[c] ? reading[c] : NAN;
    }
    if (sp_preview_controller_step(&m->controller, y, &dropped) == SP_ERROR_DIVERGED) {
        /* As controller.PreviewController._diverged: left as it was, Discard until fmi2Reset. */
        fmu_text_clear(message);
        fmu_text_append(message, "the state estimate is no longer finite at step ");
        fmu_text_append_integer(message, m->controller.step_count);
        fmu_text_append(message, " (the next command would be ");
        fmu_text_append_real(message, m->controller.rejected_command);
        fmu_text_append(message, " N); the controller must be reset");
        return FMU_MODEL_FAILED;
    }
    first = dropped & ~m->warned;
    if (first == 0) {
        return FMU_MODEL_OK;
    }
    m->warned |= first;
    fmu_text_clear(message);
    for (c = 0; c < SP_MAX_CHANNELS; ++c) {
        if (first & (1u << c)) {
            if (message->length > 0) {
                fmu_text_append(message, "; ");
            }
            fmu_text_append(message, "t=");
            fmu_text_append_real(message, time);
            fmu_text_append(message, " s: ");
            fmu_text_append(message, CHANNEL_NAMES[c]);
            if (isfinite(reading[c])) {
                fmu_text_append(message, " is beyond its plausible range +-");
                fmu_text_append_real(message, m->range[c]);
                fmu_text_append(message, " (");
                fmu_text_append(message, RANGE_KEYS[c]);
                fmu_text_append(message, ") (");
            } else {
                fmu_text_append(message, " is not finite (");
            }
            fmu_text_append_real(message, reading[c]);
            fmu_text_append(message, "); that channel is left out of the update (further dropouts are counted, "
                                     "not logged)");
        }
    }
    return FMU_MODEL_WARNING;
}

/* The evolving state: this record, then the estimate as the controller stores it (n doubles,
 * sp_preview_controller_save: the car's states, then the command ring and the road ring from
 * index 0; the dense step's xh in order). */
typedef struct controller_state {
    double command;
    int64_t step_count;                /* the FMU's count of completed steps */
    int64_t dropouts[SP_MAX_CHANNELS]; /* each 0..step_count, 0 for a channel the design lacks */
    int64_t warned;                    /* channels whose first dropout was logged: a mask of the design's */
    int64_t command_head;              /* where u(k-l) is in the command ring: 0..l-1 (0 without a ring) */
    int64_t road_head;                 /* where w1(k) is in the road ring: 0..Np (0 without a ring) */
} controller_state;

static int64_t last_head(size_t length)
{
    return length > 0 ? (int64_t)length - 1 : 0;
}

static size_t state_size(const void *model)
{
    const controller_model *m = (const controller_model *)model;
    return sizeof(controller_state) + m->controller.n * sizeof(double);
}

static void save_state(const void *model, unsigned char *blob)
{
    const controller_model *m = (const controller_model *)model;
    controller_state s;
    size_t c, heads[2];
    memset(&s, 0, sizeof s);
    s.command = m->controller.command;
    s.step_count = m->controller.step_count;
    for (c = 0; c < SP_MAX_CHANNELS; ++c) {
        s.dropouts[c] = m->controller.dropouts[c];
    }
    s.warned = m->warned;
    sp_preview_controller_save(&m->controller, blob + sizeof s, heads);
    s.command_head = (int64_t)heads[0];
    s.road_head = (int64_t)heads[1];
    memcpy(blob, &s, sizeof s);
}

static int check_state(const void *model, const unsigned char *blob, long steps, fmu_text *message)
{
    const controller_model *m = (const controller_model *)model;
    const int64_t channels = (int64_t)m->controller.m;
    controller_state s;
    int64_t c;
    memcpy(&s, blob, sizeof s);
    if (fmu_check_range(message, "controller state", "step_count", s.step_count, steps, steps,
                        " (the FMU's count of completed steps)") != 0 ||
        fmu_check_range(message, "controller state", "warned", s.warned, 0, ((int64_t)1 << channels) - 1,
                        " (a mask of the design's channels)") != 0 ||
        fmu_check_range(message, "controller state", "command_head", s.command_head, 0,
                        last_head(m->controller.ring_length[0]), " (an index into the command ring)") != 0 ||
        fmu_check_range(message, "controller state", "road_head", s.road_head, 0,
                        last_head(m->controller.ring_length[1]), " (an index into the road ring)") != 0) {
        return -1;
    }
    for (c = 0; c < SP_MAX_CHANNELS; ++c) {
        if (fmu_check_range(message, "controller state", CHANNEL_NAMES[c], s.dropouts[c], 0,
                            c < channels ? s.step_count : 0, " dropouts (0..step_count, 0 for a channel "
                                                             "the design lacks)") != 0) {
            return -1;
        }
    }
    for (c = 0; c <= (int64_t)m->controller.n; ++c) {  /* the command, then the estimate as stored */
        double value;
        if (c == 0) {
            value = s.command;
        } else {
            memcpy(&value, blob + sizeof s + (size_t)(c - 1) * sizeof(double), sizeof value);
        }
        if (!isfinite(value)) {
            fmu_text_append(message, "controller state: ");
            if (c == 0) {
                fmu_text_append(message, "the command");
            } else {
                fmu_text_append(message, "estimate element ");
                fmu_text_append_integer(message, (long)(c - 1));
                fmu_text_append(message, " (as stored)");
            }
            fmu_text_append(message, " must be finite, got ");
            fmu_text_append_real(message, value);
            return -1;
        }
    }
    return 0;
}

static void restore_state(void *model, const unsigned char *blob)
{
    controller_model *m = (controller_model *)model;
    controller_state s;
    size_t c, heads[2];
    memcpy(&s, blob, sizeof s);
    m->controller.command = s.command;
    m->controller.step_count = (long)s.step_count;
    for (c = 0; c < SP_MAX_CHANNELS; ++c) {
        m->controller.dropouts[c] = (long)s.dropouts[c];
    }
    m->warned = (unsigned)s.warned;
    heads[0] = (size_t)s.command_head;
    heads[1] = (size_t)s.road_head;
    sp_preview_controller_load(&m->controller, blob + sizeof s, heads);
}

const fmu_model fmu_controller_model = {create, destroy, outputs, step, state_size, save_state, check_state,
                                        restore_state};
