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

/* State: x (4), the command ring, its head, k, the generator, the noise of step k and the previous
 * road inputs with the road-height warning's flag. */
static size_t state_size(const void *model)
{
    const plant_model *m = (const plant_model *)model;
    return sizeof m->plant.state + (size_t)m->plant.delay_steps * sizeof(double) + sizeof m->plant.head +
           sizeof m->plant.step_count + sizeof m->plant.rng + sizeof m->plant.noise + sizeof m->road +
           sizeof m->has_road + sizeof m->road_warned;
}

#define SAVE(field) (memcpy(blob, &p->field, sizeof p->field), blob += sizeof p->field)
#define LOAD(field) (memcpy(&p->field, blob, sizeof p->field), blob += sizeof p->field)

static void save_state(const void *model, unsigned char *blob)
{
    const plant_model *m = (const plant_model *)model;
    const sp_quarter_car_plant *p = &m->plant;
    SAVE(state);
    memcpy(blob, p->commands, (size_t)p->delay_steps * sizeof(double));
    blob += (size_t)p->delay_steps * sizeof(double);
    SAVE(head);
    SAVE(step_count);
    SAVE(rng);
    SAVE(noise);
    memcpy(blob, m->road, sizeof m->road);
    blob += sizeof m->road;
    memcpy(blob, &m->has_road, sizeof m->has_road);
    blob += sizeof m->has_road;
    memcpy(blob, &m->road_warned, sizeof m->road_warned);
}

static void restore_state(void *model, const unsigned char *blob)
{
    plant_model *m = (plant_model *)model;
    sp_quarter_car_plant *p = &m->plant;
    LOAD(state);
    memcpy(p->commands, blob, (size_t)p->delay_steps * sizeof(double));
    blob += (size_t)p->delay_steps * sizeof(double);
    LOAD(head);
    LOAD(step_count);
    LOAD(rng);
    LOAD(noise);
    memcpy(m->road, blob, sizeof m->road);
    blob += sizeof m->road;
    memcpy(&m->has_road, blob, sizeof m->has_road);
    blob += sizeof m->has_road;
    memcpy(&m->road_warned, blob, sizeof m->road_warned);
}

const fmu_model fmu_plant_model = {create, destroy, outputs, step, state_size, save_state, restore_state};
