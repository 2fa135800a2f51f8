/* The plant FMU's model: the quarter car with its true actuator delay, sampled exactly (precise
 * integration), and its noisy sensors (sp_quarter_car_plant).
 *
 * At t_k the outputs use the force in effect on [t_k, t_k+1], u(k - l); for l = 0 that is the
 * control_command input just set (declared as a dependency in the model description).
 */
#include <math.h>
#include <string.h>

#include "fmu_config.h"
#include "fmu_models.h"

typedef struct plant_model {
    sp_quarter_car_plant plant;
    double road[2];    /* road_height and road_rate of the previous step: z0(k+1) = z0(k) + Ts w1(k)
                        * within FMU_ROAD_HEIGHT_TOLERANCE (1 m + max |z0|), else one warning */
    int has_road;      /* road[] holds a step's inputs */
    int road_warned;   /* the road-height warning was logged */
} plant_model;

static void destroy(const sp_allocator *allocator, void *model)
{
    plant_model *m = (plant_model *)model;
    sp_quarter_car_plant_free(&m->plant, allocator);
    sp_release(allocator, m);
}

static fmu_model_status create(const sp_allocator *allocator, const fmu_value *v, const char *resource_dir,
                               void **model, fmu_text *message)
{
    const sp_quarter_car car = FMU_QUARTER_CAR(v);
    sp_error error = {SP_OK, NULL, 0.0};
    plant_model *m;
    long l = 0;
    const double ts = v[VR_CONTROLLER_SAMPLE_TIME].real;
    double intensity[2];
    (void)resource_dir;
    fmu_steps_of("plant.delay", v[VR_PLANT_DELAY].real, ts, &l, message);
    intensity[0] = v[VR_NOISE_SUSPENSION_TRAVEL].real;
    intensity[1] = v[VR_NOISE_BODY_ACCELERATION].real;
    m = (plant_model *)sp_allocate_bytes(allocator, sizeof *m);
    if (m == NULL) {
        fmu_text_append(message, "out of memory");
        return FMU_MODEL_FAILED;
    }
    if (sp_quarter_car_plant_create(&m->plant, &car, ts, (int)l, intensity, (uint64_t)v[VR_NOISE_SEED].integer,
                                    allocator, &error) != SP_OK) {
        fmu_text_clear(message);
        fmu_append_core_error(message, &error);
        sp_release(allocator, m);
        return FMU_MODEL_FAILED;
    }
    m->has_road = 0;
    m->road_warned = 0;
    *model = m;
    return FMU_MODEL_OK;
}

static void outputs(void *model, fmu_value *v)
{
    const plant_model *m = (const plant_model *)model;
    sp_plant_outputs o;
    sp_quarter_car_plant_outputs(&m->plant, v[VR_CONTROL_COMMAND].real, v[VR_ROAD_HEIGHT].real, &o);
    v[VR_BODY_ACCELERATION].real = o.body_acceleration;
    v[VR_SUSPENSION_TRAVEL].real = o.suspension_travel;
    v[VR_TIRE_DEFLECTION].real = o.tire_deflection;
    v[VR_CONTROL_FORCE].real = o.control_force;
    v[VR_MEASURED_SUSPENSION_TRAVEL].real = o.measured_suspension_travel;
    v[VR_MEASURED_BODY_ACCELERATION].real = o.measured_body_acceleration;
    v[VR_BODY_DISPLACEMENT].real = o.body_displacement;
    v[VR_WHEEL_DISPLACEMENT].real = o.wheel_displacement;
}

static fmu_model_status step(void *model, const fmu_value *v, fmu_text *message)
{
    plant_model *m = (plant_model *)model;
    const double command = v[VR_CONTROL_COMMAND].real, rate = v[VR_ROAD_RATE].real;
    const double height = v[VR_ROAD_HEIGHT].real, ts = m->plant.sample_time;
    fmu_model_status done = FMU_MODEL_OK;
    if (m->has_road && !m->road_warned) {
        const double gap = height - m->road[0] - ts * m->road[1];
        const double scale = 1.0 + fmax(fabs(height), fabs(m->road[0]));
        if (fabs(gap) > FMU_ROAD_HEIGHT_TOLERANCE * scale) {  /* plant.ROAD_HEIGHT_TOLERANCE */
            m->road_warned = 1;
            fmu_text_clear(message);
            fmu_text_append(message, "t=");
            fmu_text_append_real(message, (double)m->plant.step_count * ts);
            fmu_text_append(message, " s: road_height moved by ");
            fmu_text_append_real(message, height - m->road[0]);
            fmu_text_append(message, " m over the last step, road_rate explains ");
            fmu_text_append_real(message, ts * m->road[1]);
            fmu_text_append(message, " m: the dynamics follow road_rate only, road_height only offsets "
                                     "body_displacement and wheel_displacement (not logged again)");
            done = FMU_MODEL_WARNING;
        }
    }
    m->road[0] = height;
    m->road[1] = rate;
    m->has_road = 1;
    if (sp_quarter_car_plant_step(&m->plant, command, rate) == SP_OK) {
        return done;
    }
    fmu_text_clear(message);
    fmu_text_append(message, "control_command and road_rate must be finite, got ");
    fmu_text_append_real(message, command);
    fmu_text_append(message, " N and ");
    fmu_text_append_real(message, rate);
    fmu_text_append(message, " m/s");
    return FMU_MODEL_FAILED;
}

/* The evolving state: this record, then the command ring (delay_steps doubles, oldest at head). */
typedef struct plant_state {
    double x[SP_NX];
    double noise[2];
    double road[2];
    fmu_generator_state rng;
    int64_t head;        /* 0..delay_steps - 1 (0 without a delay) */
    int64_t step_count;  /* the FMU's count of completed steps */
    int64_t has_road;    /* 0 or 1 */
    int64_t road_warned; /* 0 or 1 */
} plant_state;

static size_t state_size(const void *model)
{
    const plant_model *m = (const plant_model *)model;
    return sizeof(plant_state) + (size_t)m->plant.delay_steps * sizeof(double);
}

static void save_state(const void *model, unsigned char *blob)
{
    const plant_model *m = (const plant_model *)model;
    const sp_quarter_car_plant *p = &m->plant;
    plant_state s;
    memset(&s, 0, sizeof s);
    memcpy(s.x, p->state, sizeof s.x);
    memcpy(s.noise, p->noise, sizeof s.noise);
    memcpy(s.road, m->road, sizeof s.road);
    fmu_save_generator(&p->rng, &s.rng);
    s.head = p->head;
    s.step_count = p->step_count;
    s.has_road = m->has_road;
    s.road_warned = m->road_warned;
    memcpy(blob, &s, sizeof s);
    memcpy(blob + sizeof s, p->commands, (size_t)p->delay_steps * sizeof(double));
}

static int check_state(const void *model, const unsigned char *blob, long steps, fmu_text *message)
{
    const plant_model *m = (const plant_model *)model;
    const int64_t l = m->plant.delay_steps;
    plant_state s;
    memcpy(&s, blob, sizeof s);
    if (fmu_check_range(message, "plant state", "head", s.head, 0, l > 0 ? l - 1 : 0,
                        " (the command ring of plant.delay)") != 0 ||
        fmu_check_range(message, "plant state", "step_count", s.step_count, steps, steps,
                        " (the FMU's count of completed steps)") != 0 ||
        fmu_check_range(message, "plant state", "has_road", s.has_road, 0, 1, " (a flag)") != 0 ||
        fmu_check_range(message, "plant state", "road_warned", s.road_warned, 0, 1, " (a flag)") != 0) {
        return -1;
    }
    return fmu_check_generator(message, "plant state", "the sensor generator", &s.rng, SP_SENSOR_STREAM,
                               2u * ((uint64_t)s.step_count + 1u));
}

static void restore_state(void *model, const unsigned char *blob)
{
    plant_model *m = (plant_model *)model;
    sp_quarter_car_plant *p = &m->plant;
    plant_state s;
    memcpy(&s, blob, sizeof s);
    memcpy(p->state, s.x, sizeof s.x);
    memcpy(p->noise, s.noise, sizeof s.noise);
    memcpy(m->road, s.road, sizeof s.road);
    fmu_load_generator(&p->rng, &s.rng);
    p->head = (int)s.head;
    p->step_count = (long)s.step_count;
    m->has_road = (int)s.has_road;
    m->road_warned = (int)s.road_warned;
    memcpy(p->commands, blob + sizeof s, (size_t)p->delay_steps * sizeof(double));
}

const fmu_model fmu_plant_model = {create, destroy, outputs, step, state_size, save_state, check_state,
                                   restore_state};
