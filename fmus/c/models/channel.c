/*
 * channel.c - Channel: the link model's vector face as an FMU (DESIGN.md §5).
 *
 * Each doStep(t, h) offers the inputs u as the sample taken at t and outputs,
 * at t + h, the newest vector delivered by then (tw_channel_step of
 * fmus/c/link/tw_link.c: rate thinning, delay + truncated-normal jitter,
 * Gilbert-Elliott loss, stale policy). Tunable link parameters changed during
 * the run take effect at the next step, with the random streams unshifted.
 * Variables: fmus/models/channel.py.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tw_fmu.h"
#include "tw_link.h"

#define WIDTH 6

static const uint32_t VR_U[WIDTH] = {VR_u_1, VR_u_2, VR_u_3, VR_u_4, VR_u_5, VR_u_6};
static const uint32_t VR_Y[WIDTH] = {VR_y_1, VR_y_2, VR_y_3, VR_y_4, VR_y_5, VR_y_6};

typedef struct {
    tw_channel *ch;
    tw_link_params params; /* what the channel runs with */
} channel_state;

static tw_link_params params_of(const tw_instance *c) {
    tw_link_params p;
    memset(&p, 0, sizeof p);
    p.rate_hz = c->real[VR_rate_hz];
    p.delay_ms = c->real[VR_delay_ms];
    p.jitter_ms = c->real[VR_jitter_ms];
    p.loss = c->real[VR_loss];
    p.burst_length = c->real[VR_burst_length];
    p.width = WIDTH;
    return p;
}

int tw_model_create(tw_instance *c) {
    channel_state *s = calloc(1, sizeof *s);
    c->model = s;
    return s == NULL;
}

void tw_model_destroy(tw_instance *c) {
    channel_state *s = c->model;
    if (s == NULL) return;
    tw_channel_free(s->ch);
    free(s);
    c->model = NULL;
}

int tw_model_check(const tw_instance *c, char *msg, size_t msg_len) {
    const tw_link_params p = params_of(c);
    return tw_link_check_params(&p, msg, msg_len) != 0;
}

static void write_outputs(tw_instance *c, const double y[WIDTH], int valid, double age_s) {
    for (int i = 0; i < WIDTH; ++i) c->real[VR_Y[i]] = y[i];
    c->boolean[VR_valid] = valid != 0;
    c->real[VR_age_s] = age_s;
}

int tw_model_initialize(tw_instance *c, char *msg, size_t msg_len) {
    channel_state *s = c->model;
    tw_channel_free(s->ch);
    s->params = params_of(c);
    const uint64_t seed = (uint64_t)(uint32_t)c->integer[VR_seed];
    s->ch = tw_channel_new(&s->params, seed, msg, msg_len);
    if (s->ch == NULL) return 1;
    const double zero[WIDTH] = {0.0};
    write_outputs(c, zero, 0, 0.0);
    return 0;
}

int tw_model_step(tw_instance *c, double t, double h, char *msg, size_t msg_len) {
    channel_state *s = c->model;
    const tw_link_params p = params_of(c);
    if (memcmp(&p, &s->params, sizeof p) != 0) {
        if (tw_channel_set_params(s->ch, &p, msg, msg_len) != 0) return 1;
        s->params = p;
    }
    double u[WIDTH], y[WIDTH];
    for (int i = 0; i < WIDTH; ++i) u[i] = c->real[VR_U[i]];
    int valid = 0;
    double age_s = 0.0;
    const int status = tw_channel_step_s(s->ch, t, h, u, y, &valid, &age_s);
    write_outputs(c, y, valid, age_s);
    if (status != 0) {
        snprintf(msg, msg_len, "channel step failed at t = %g: %s", t, tw_link_strerror(status));
        return 1;
    }
    return 0;
}
