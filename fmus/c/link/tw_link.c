/*
 * tw_link.c -- the telewalk link model (see tw_link.h for the model and the API).
 *
 * DESIGN.md section 5: one piece of plain C with two faces, the packet face the network
 * site applies to every message and the vector channel FMI tools use; the paper's
 * Sec. V-A link is 50 Hz with about 280 ms round trip (140 ms + 140 ms) and < 1 % loss.
 */
#include "tw_link.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- constants --------------------------------------------------------------------- */

/** Phi(-3), the standard normal CDF at -3 (50-digit value rounded to double). */
#define TW_PHI_MINUS_3 0.0013498980316300946
/** Phi(3) - Phi(-3) = 1 - 2*Phi(-3). */
#define TW_PHI_SPAN_3 0.9973002039367398
/** 2^-53: a 53-bit integer times this is a double in [0, 1). */
#define TW_TWO_POW_MINUS_53 (1.0 / 9007199254740992.0)
/** Bits dropped from a 64-bit draw to keep the 53 a double holds. */
#define TW_DRAW_SHIFT 11
/** Largest delay + 3 sigma, ms: 1e12 ms = 1e18 ns keeps every due time inside int64. */
#define TW_MAX_DELAY_MS 1e12
/** Longest tick period, ns (rate_hz >= 1e-9), so tick arithmetic stays inside int64. */
#define TW_MAX_PERIOD_NS 1e18
/** Pending-slot value meaning "the sample was thinned at once, it holds no slot". */
#define TW_NO_SLOT UINT32_MAX
/** Vectors in flight beyond floor(D/P), D = the largest delay: at the moment a step puts
 *  new vectors in flight, the older ones were sent at distinct ticks of a window of length
 *  <= D (at most floor(D/P) + 1 of them) and the step adds at most 2 (the sample waiting
 *  from the step before and its own, when it falls on a tick). */
#define TW_FLIGHT_MARGIN 3
/** Transmissions collected per advance call inside a channel step. */
#define TW_CHANNEL_TX_CHUNK 4

/* ---- instances --------------------------------------------------------------------- */

/** A sample waiting for the tick that carries it (one per scheduled tick). */
typedef struct tw_pending {
    int64_t seq;
    int64_t t_sample_ns;
    int64_t tick_ns;
    uint64_t order; /* offer counter: among equal t_sample the later offer is newer */
    uint32_t slot;  /* stable index for the channel's stored vector */
} tw_pending;

struct tw_link {
    tw_link_params params;
    /* derived from params */
    int64_t period_ns;
    double delay_ns;
    double jitter_ns;
    int independent;
    double p, q, r;
    /* random streams: xoshiro256** states */
    uint64_t delay_rng[4];
    uint64_t loss_rng[4];
    /* ticks */
    int64_t next_tick_ns;
    int64_t last_tick_ns;
    int has_last_tick;
    /* sender slots */
    size_t n_pending;
    tw_pending pending[TW_LINK_MAX_PENDING];
    size_t n_free;
    uint32_t free_slots[TW_LINK_MAX_PENDING];
    uint64_t offer_count;
    /* loss chain and order policy */
    int bad;
    int has_accepted;
    int64_t newest_accepted_ns;
    /* statistics */
    uint64_t offered, sent, thinned, late, lost, delivered, stale, bursts;
    double delay_mean_ms; /* Welford running mean and sum of squared deviations */
    double delay_m2;
    double hist_lo_ms;
    size_t hist_bins;
    uint64_t* hist;
};

/** A vector on its way to the receiver. */
typedef struct tw_flight {
    tw_link_tx tx;
    size_t row; /* its row in tw_channel.flight_val */
} tw_flight;

struct tw_channel {
    tw_link link;
    uint32_t width;
    double* pending_val; /* TW_LINK_MAX_PENDING rows of width: the vector of each slot */
    double* flight_val;  /* TW_LINK_MAX_PENDING rows of width */
    size_t n_flight;
    tw_flight flight[TW_LINK_MAX_PENDING];
    size_t n_free_rows;
    size_t free_rows[TW_LINK_MAX_PENDING];
    double held[TW_LINK_MAX_WIDTH];
    int valid;
    int64_t held_t_sample_ns;
    int64_t steps;
    size_t n_last_tx;
    tw_link_tx last_tx[TW_CHANNEL_TX_CHUNK];
};

/* ---- messages ---------------------------------------------------------------------- */

static int fail(char* msg, size_t msg_len, int status, const char* fmt, ...) {
    if (msg != NULL && msg_len > 0) {
        va_list args;
        va_start(args, fmt);
        vsnprintf(msg, msg_len, fmt, args);
        va_end(args);
    }
    return status;
}

static void clear_msg(char* msg, size_t msg_len) {
    if (msg != NULL && msg_len > 0) {
        msg[0] = '\0';
    }
}

const char* tw_link_error_field(int status) {
    switch (status) {
    case TW_LINK_E_RATE: return "rate_hz";
    case TW_LINK_E_DELAY: return "delay_ms";
    case TW_LINK_E_JITTER: return "jitter_ms";
    case TW_LINK_E_LOSS: return "loss";
    case TW_LINK_E_BURST: return "burst_length";
    case TW_LINK_E_WIDTH: return "width";
    case TW_LINK_E_BUFFER: return "delay_ms";
    default: return NULL;
    }
}

const char* tw_link_strerror(int status) {
    switch (status) {
    case TW_LINK_OK: return "ok";
    case TW_LINK_E_RATE: return "bad rate_hz";
    case TW_LINK_E_DELAY: return "bad delay_ms";
    case TW_LINK_E_JITTER: return "bad jitter_ms";
    case TW_LINK_E_LOSS: return "bad loss";
    case TW_LINK_E_BURST: return "bad burst_length";
    case TW_LINK_E_WIDTH: return "bad width";
    case TW_LINK_E_BUFFER: return "delay beyond the buffer";
    case TW_LINK_E_NULL: return "a required pointer is NULL";
    case TW_LINK_E_FULL: return "every pending slot is taken (TW_LINK_MAX_PENDING)";
    case TW_LINK_E_LOST: return "the transmission was lost, it cannot be delivered";
    case TW_LINK_E_ARG: return "bad argument";
    case TW_LINK_E_NOMEM: return "out of memory";
    case TW_LINK_E_OVERFLOW: return "more vectors in flight than the buffer holds";
    default: return "unknown status";
    }
}

/* ---- parameters -------------------------------------------------------------------- */

size_t tw_link_capacity(void) {
    return TW_LINK_MAX_PENDING;
}

uint32_t tw_link_max_width(void) {
    return TW_LINK_MAX_WIDTH;
}

/** Sender tick period P = round(1e9 / rate_hz) ns, as a double (checked before use). */
static double period_of(double rate_hz) {
    return nearbyint((double)TW_LINK_NS_PER_S / rate_hz);
}

/** Largest one-way delay d + 3s, ns, rounded up: no due time is later than t_send + it. */
static double max_delay_ns(const tw_link_params* p) {
    return ceil((p->delay_ms + TW_LINK_TRUNCATION_SIGMAS * p->jitter_ms) *
                (double)TW_LINK_NS_PER_MS);
}

/** Most vectors one parameter set can put in flight: floor(D/P) + TW_FLIGHT_MARGIN. */
static double flight_bound(const tw_link_params* p) {
    return floor(max_delay_ns(p) / period_of(p->rate_hz)) + TW_FLIGHT_MARGIN;
}

int tw_link_check_params(const tw_link_params* p, char* msg, size_t msg_len) {
    clear_msg(msg, msg_len);
    if (p == NULL) {
        return fail(msg, msg_len, TW_LINK_E_NULL, "params: NULL");
    }
    if (!isfinite(p->rate_hz)) {
        return fail(msg, msg_len, TW_LINK_E_RATE, "rate_hz: must be a finite number, got %g",
                    p->rate_hz);
    }
    if (!isfinite(p->delay_ms)) {
        return fail(msg, msg_len, TW_LINK_E_DELAY, "delay_ms: must be a finite number, got %g",
                    p->delay_ms);
    }
    if (!isfinite(p->jitter_ms)) {
        return fail(msg, msg_len, TW_LINK_E_JITTER,
                    "jitter_ms: must be a finite number, got %g", p->jitter_ms);
    }
    if (!isfinite(p->loss)) {
        return fail(msg, msg_len, TW_LINK_E_LOSS, "loss: must be a finite number, got %g",
                    p->loss);
    }
    if (!isfinite(p->burst_length)) {
        return fail(msg, msg_len, TW_LINK_E_BURST,
                    "burst_length: must be a finite number, got %g", p->burst_length);
    }
    if (p->rate_hz <= 0.0) {
        return fail(msg, msg_len, TW_LINK_E_RATE, "rate_hz: must be > 0, got %.15g", p->rate_hz);
    }
    if (period_of(p->rate_hz) < 1.0) {
        return fail(msg, msg_len, TW_LINK_E_RATE,
                    "rate_hz: the tick period round(1e9/rate_hz) must be >= 1 ns, got %.15g",
                    p->rate_hz);
    }
    if (period_of(p->rate_hz) > TW_MAX_PERIOD_NS) {
        return fail(msg, msg_len, TW_LINK_E_RATE,
                    "rate_hz: the tick period round(1e9/rate_hz) must be <= %g ns, got %.15g",
                    TW_MAX_PERIOD_NS, p->rate_hz);
    }
    if (p->delay_ms < 0.0) {
        return fail(msg, msg_len, TW_LINK_E_DELAY, "delay_ms: must be >= 0, got %.15g",
                    p->delay_ms);
    }
    if (p->jitter_ms < 0.0) {
        return fail(msg, msg_len, TW_LINK_E_JITTER, "jitter_ms: must be >= 0, got %.15g",
                    p->jitter_ms);
    }
    if (p->delay_ms - TW_LINK_TRUNCATION_SIGMAS * p->jitter_ms < 0.0) {
        return fail(msg, msg_len, TW_LINK_E_JITTER,
                    "jitter_ms: delay_ms - 3*jitter_ms must be >= 0, got jitter_ms=%.15g "
                    "with delay_ms=%.15g",
                    p->jitter_ms, p->delay_ms);
    }
    if (p->delay_ms + TW_LINK_TRUNCATION_SIGMAS * p->jitter_ms > TW_MAX_DELAY_MS) {
        return fail(msg, msg_len, TW_LINK_E_DELAY,
                    "delay_ms: delay_ms + 3*jitter_ms must be <= %g ms, got delay_ms=%.15g "
                    "with jitter_ms=%.15g",
                    TW_MAX_DELAY_MS, p->delay_ms, p->jitter_ms);
    }
    if (!(p->loss >= 0.0 && p->loss < 1.0)) {
        return fail(msg, msg_len, TW_LINK_E_LOSS, "loss: must be in [0, 1), got %.15g", p->loss);
    }
    if (p->burst_length < TW_LINK_MIN_BURST_LENGTH) {
        return fail(msg, msg_len, TW_LINK_E_BURST, "burst_length: must be >= 1, got %.15g",
                    p->burst_length);
    }
    if (p->width > TW_LINK_MAX_WIDTH) {
        return fail(msg, msg_len, TW_LINK_E_WIDTH, "width: must be <= %d, got %u",
                    TW_LINK_MAX_WIDTH, (unsigned)p->width);
    }
    if (p->width > 0 && flight_bound(p) > (double)TW_LINK_MAX_PENDING) {
        return fail(msg, msg_len, TW_LINK_E_BUFFER,
                    "delay_ms: delay beyond the buffer: delay_ms + 3*jitter_ms = %.15g ms at "
                    "rate_hz = %.15g puts up to %.0f vectors in flight, the buffer holds "
                    "TW_LINK_MAX_PENDING = %d",
                    p->delay_ms + TW_LINK_TRUNCATION_SIGMAS * p->jitter_ms, p->rate_hz,
                    flight_bound(p), TW_LINK_MAX_PENDING);
    }
    return TW_LINK_OK;
}

/** Cache the derived quantities of *p (already checked). */
static void derive(tw_link* L, const tw_link_params* p) {
    L->params = *p;
    L->period_ns = (int64_t)period_of(p->rate_hz);
    L->delay_ns = p->delay_ms * (double)TW_LINK_NS_PER_MS;
    L->jitter_ns = p->jitter_ms * (double)TW_LINK_NS_PER_MS;
    /* independent Bernoulli(p) when p = 0 or L <= 1/(1 - p): a Gilbert chain with so
     * short a mean burst would need rho = 1 - q - r <= 0 */
    L->independent = p->loss == 0.0 || p->burst_length <= 1.0 / (1.0 - p->loss);
    L->p = p->loss;
    L->r = 1.0 / p->burst_length;         /* P(bad -> good) = 1/L */
    L->q = p->loss * L->r / (1.0 - p->loss); /* P(good -> bad), so that P(bad) = p */
}

/* ---- random numbers ---------------------------------------------------------------- */

static uint64_t splitmix64(uint64_t* x) {
    uint64_t z = (*x += UINT64_C(0x9e3779b97f4a7c15));
    z = (z ^ (z >> 30)) * UINT64_C(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94d049bb133111eb);
    return z ^ (z >> 31);
}

static uint64_t rotl(uint64_t x, int k) {
    return (x << k) | (x >> (64 - k));
}

/** xoshiro256** (Blackman & Vigna): one 64-bit draw. */
static uint64_t xoshiro_next(uint64_t s[4]) {
    const uint64_t result = rotl(s[1] * 5, 7) * 9;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

/** Advance s by 2^128 draws: the start of a non-overlapping stream. */
static void xoshiro_jump(uint64_t s[4]) {
    static const uint64_t jump[4] = {UINT64_C(0x180ec6d33cfd0aba), UINT64_C(0xd5a61266f0c9392c),
                                     UINT64_C(0xa9582618e03fc9aa), UINT64_C(0x39abdc4529b1661c)};
    uint64_t t[4] = {0, 0, 0, 0};
    for (int i = 0; i < 4; i++) {
        for (int b = 0; b < 64; b++) {
            if (jump[i] & (UINT64_C(1) << b)) {
                for (int w = 0; w < 4; w++) {
                    t[w] ^= s[w];
                }
            }
            xoshiro_next(s);
        }
    }
    memcpy(s, t, sizeof t);
}

static void seed_streams(tw_link* L, uint64_t seed) {
    uint64_t x = seed;
    for (int w = 0; w < 4; w++) {
        L->delay_rng[w] = splitmix64(&x);
    }
    memcpy(L->loss_rng, L->delay_rng, sizeof L->loss_rng);
    xoshiro_jump(L->loss_rng);
}

/**
 * Phi^-1(p) for p in (0, 1): Wichura, "Algorithm AS 241: The percentage points of the
 * normal distribution", Appl. Statist. 37 (1988) 477-484, PPND16 (about 1e-16 relative).
 */
static double norm_ppf(double p) {
    const double q = p - 0.5;
    double r, val;
    if (fabs(q) <= 0.425) {
        r = 0.180625 - q * q;
        return q *
               (((((((r * 2509.0809287301226727 + 33430.575583588128105) * r +
                     67265.770927008700853) * r + 45921.953931549871457) * r +
                   13731.693765509461125) * r + 1971.5909503065514427) * r +
                 133.14166789178437745) * r + 3.387132872796366608) /
               (((((((r * 5226.495278852545925 + 28729.085735721942674) * r +
                     39307.89580009271061) * r + 21213.794301586595867) * r +
                   5394.1960214247511077) * r + 687.1870074920579083) * r +
                 42.313330701600911252) * r + 1.0);
    }
    r = q < 0.0 ? p : 1.0 - p;
    r = sqrt(-log(r));
    if (r <= 5.0) {
        r -= 1.6;
        val = (((((((r * 7.7454501427834140764e-4 + 0.0227238449892691845833) * r +
                    0.24178072517745061177) * r + 1.27045825245236838258) * r +
                  3.64784832476320460504) * r + 5.7694972214606914055) * r +
                4.6303378461565452959) * r + 1.42343711074968357734) /
              (((((((r * 1.05075007164441684324e-9 + 5.475938084995344946e-4) * r +
                    0.0151986665636164571966) * r + 0.14810397642748007459) * r +
                  0.68976733498510000455) * r + 1.6763848301838038494) * r +
                2.05319162663775882187) * r + 1.0);
    } else {
        r -= 5.0;
        val = (((((((r * 2.01033439929228813265e-7 + 2.71155556874348757815e-5) * r +
                    0.0012426609473880784386) * r + 0.026532189526576123093) * r +
                  0.29656057182850489123) * r + 1.7848265399172913358) * r +
                5.4637849111641143699) * r + 6.6579046435011037772) /
              (((((((r * 2.04426310338993978564e-15 + 1.4215117583164458887e-7) * r +
                    1.8463183175100546818e-5) * r + 7.868691311456132591e-4) * r +
                  0.0148753612908506148525) * r + 0.13692988092273580531) * r +
                0.59983220655588793769) * r + 1.0);
    }
    return q < 0.0 ? -val : val;
}

/** z ~ N(0, 1) truncated to [-3, 3] by the inverse CDF: one draw of the delay stream. */
static double draw_truncated_normal(tw_link* L) {
    const uint64_t k = xoshiro_next(L->delay_rng) >> TW_DRAW_SHIFT;
    const double v = ((double)k + 0.5) * TW_TWO_POW_MINUS_53; /* in (0, 1) */
    double z = norm_ppf(TW_PHI_MINUS_3 + v * TW_PHI_SPAN_3);
    if (z < -TW_LINK_TRUNCATION_SIGMAS) {
        z = -TW_LINK_TRUNCATION_SIGMAS;
    } else if (z > TW_LINK_TRUNCATION_SIGMAS) {
        z = TW_LINK_TRUNCATION_SIGMAS;
    }
    return z;
}

/** u in [0, 1): one draw of the loss stream. */
static double draw_uniform(tw_link* L) {
    return (double)(xoshiro_next(L->loss_rng) >> TW_DRAW_SHIFT) * TW_TWO_POW_MINUS_53;
}

/* ---- packet face ------------------------------------------------------------------- */

/** Size the histogram from the current parameters: bins floor(d-3s) .. ceil(d+3s). */
static int init_histogram(tw_link* L) {
    const tw_link_params* p = &L->params;
    const double lo = floor(p->delay_ms - TW_LINK_TRUNCATION_SIGMAS * p->jitter_ms);
    const double hi = ceil(p->delay_ms + TW_LINK_TRUNCATION_SIGMAS * p->jitter_ms);
    double bins = nearbyint((hi - lo) / TW_LINK_HISTOGRAM_BIN_MS);
    if (bins < 1.0) {
        bins = 1.0;
    }
    if (bins > (double)(SIZE_MAX / sizeof(uint64_t))) {
        return TW_LINK_E_NOMEM;
    }
    if (L->hist == NULL || L->hist_bins != (size_t)bins) {
        uint64_t* hist = (uint64_t*)calloc((size_t)bins, sizeof(uint64_t));
        if (hist == NULL) {
            return TW_LINK_E_NOMEM;
        }
        free(L->hist);
        L->hist = hist;
    } else {
        memset(L->hist, 0, (size_t)bins * sizeof(uint64_t));
    }
    L->hist_lo_ms = lo;
    L->hist_bins = (size_t)bins;
    return TW_LINK_OK;
}

/** Everything but the parameters and the histogram storage back to the start. */
static int init_state(tw_link* L, uint64_t seed) {
    seed_streams(L, seed);
    L->next_tick_ns = 0;
    L->last_tick_ns = 0;
    L->has_last_tick = 0;
    L->n_pending = 0;
    L->n_free = TW_LINK_MAX_PENDING;
    for (size_t i = 0; i < TW_LINK_MAX_PENDING; i++) {
        L->free_slots[i] = (uint32_t)(TW_LINK_MAX_PENDING - 1 - i); /* pops 0, 1, 2 ... */
    }
    L->offer_count = 0;
    L->bad = 0;
    L->has_accepted = 0;
    L->newest_accepted_ns = 0;
    L->offered = L->sent = L->thinned = L->late = 0;
    L->lost = L->delivered = L->stale = L->bursts = 0;
    L->delay_mean_ms = 0.0;
    L->delay_m2 = 0.0;
    return init_histogram(L);
}

static int link_init(tw_link* L, const tw_link_params* p, uint64_t seed, char* msg,
                     size_t msg_len) {
    int status;
    L->hist = NULL;
    L->hist_bins = 0;
    status = tw_link_check_params(p, msg, msg_len);
    if (status != TW_LINK_OK) {
        return status;
    }
    derive(L, p);
    if (init_state(L, seed) != TW_LINK_OK) {
        return fail(msg, msg_len, TW_LINK_E_NOMEM, "out of memory for the delay histogram");
    }
    return TW_LINK_OK;
}

tw_link* tw_link_new(const tw_link_params* p, uint64_t seed, char* msg, size_t msg_len) {
    tw_link_params packet;
    tw_link* L;
    if (p == NULL) {
        fail(msg, msg_len, TW_LINK_E_NULL, "params: NULL");
        return NULL;
    }
    packet = *p;
    packet.width = 0; /* the packet face holds no vectors */
    L = (tw_link*)malloc(sizeof *L);
    if (L == NULL) {
        fail(msg, msg_len, TW_LINK_E_NOMEM, "out of memory");
        return NULL;
    }
    if (link_init(L, &packet, seed, msg, msg_len) != TW_LINK_OK) {
        free(L->hist);
        free(L);
        return NULL;
    }
    return L;
}

void tw_link_free(tw_link* link) {
    if (link != NULL) {
        free(link->hist);
        free(link);
    }
}

int tw_link_reset(tw_link* link, uint64_t seed) {
    if (link == NULL) {
        return TW_LINK_E_NULL;
    }
    return init_state(link, seed);
}

/** The tick that carries a sample taken at t: the first tick >= t among those to run. */
static int64_t tick_for(const tw_link* L, int64_t t_sample_ns) {
    const int64_t next = L->next_tick_ns;
    if (t_sample_ns <= next) {
        return next;
    }
    return next + ((t_sample_ns - next + L->period_ns - 1) / L->period_ns) * L->period_ns;
}

/** Remove pending entry i, giving its slot back. */
static void drop_pending(tw_link* L, size_t i) {
    L->free_slots[L->n_free++] = L->pending[i].slot;
    L->pending[i] = L->pending[--L->n_pending];
}

/** True when pending entry a is newer than b (later t_sample, or the same and later offer). */
static int newer(const tw_pending* a, const tw_pending* b) {
    return a->t_sample_ns > b->t_sample_ns ||
           (a->t_sample_ns == b->t_sample_ns && a->order > b->order);
}

/** Re-assign the waiting samples to the ticks of the current grid, thinning collisions. */
static void rebin_pending(tw_link* L) {
    for (size_t i = 0; i < L->n_pending; i++) {
        L->pending[i].tick_ns = tick_for(L, L->pending[i].t_sample_ns);
    }
    for (size_t i = 0; i < L->n_pending; i++) {
        size_t j = i + 1;
        while (j < L->n_pending) {
            if (L->pending[j].tick_ns != L->pending[i].tick_ns) {
                j++;
                continue;
            }
            L->thinned++;
            if (newer(&L->pending[j], &L->pending[i])) {
                const tw_pending keep = L->pending[j];
                L->pending[j] = L->pending[i];
                L->pending[i] = keep;
            }
            drop_pending(L, j); /* the older one; j now holds an unseen entry */
        }
    }
}

static int link_set_params(tw_link* L, const tw_link_params* p, char* msg, size_t msg_len) {
    const int status = tw_link_check_params(p, msg, msg_len);
    if (status != TW_LINK_OK) {
        return status;
    }
    derive(L, p);
    if (L->has_last_tick) {
        L->next_tick_ns = L->last_tick_ns + L->period_ns;
    }
    rebin_pending(L);
    return TW_LINK_OK;
}

int tw_link_set_params(tw_link* link, const tw_link_params* p, char* msg, size_t msg_len) {
    tw_link_params packet;
    if (link == NULL || p == NULL) {
        return fail(msg, msg_len, TW_LINK_E_NULL, "link or params: NULL");
    }
    packet = *p;
    packet.width = 0;
    return link_set_params(link, &packet, msg, msg_len);
}

int tw_link_get_params(const tw_link* link, tw_link_params* out) {
    if (link == NULL || out == NULL) {
        return TW_LINK_E_NULL;
    }
    *out = link->params;
    return TW_LINK_OK;
}

/** offer; *slot_out = the slot now holding the sample, TW_NO_SLOT if it was thinned. */
static int link_offer(tw_link* L, int64_t seq, int64_t t_sample_ns, uint32_t* slot_out) {
    const int64_t tick = tick_for(L, t_sample_ns);
    const int late = L->has_last_tick && t_sample_ns <= L->last_tick_ns;
    tw_pending* same = NULL;
    for (size_t i = 0; i < L->n_pending; i++) {
        if (L->pending[i].tick_ns == tick) {
            same = &L->pending[i];
            break;
        }
    }
    if (same == NULL && L->n_pending == TW_LINK_MAX_PENDING) {
        return TW_LINK_E_FULL;
    }
    L->offered++;
    L->late += (uint64_t)late;
    L->offer_count++;
    if (same != NULL) { /* one of the two is thinned: the older */
        L->thinned++;
        if (t_sample_ns >= same->t_sample_ns) {
            same->seq = seq;
            same->t_sample_ns = t_sample_ns;
            same->order = L->offer_count;
            *slot_out = same->slot;
        } else {
            *slot_out = TW_NO_SLOT;
        }
        return TW_LINK_OK;
    }
    {
        tw_pending* e = &L->pending[L->n_pending++];
        e->seq = seq;
        e->t_sample_ns = t_sample_ns;
        e->tick_ns = tick;
        e->order = L->offer_count;
        e->slot = L->free_slots[--L->n_free];
        *slot_out = e->slot;
    }
    return TW_LINK_OK;
}

int tw_link_offer(tw_link* link, int64_t seq, int64_t t_sample_ns) {
    uint32_t slot;
    if (link == NULL) {
        return TW_LINK_E_NULL;
    }
    return link_offer(link, seq, t_sample_ns, &slot);
}

/** Draw the delay and the loss of one sent packet and update the statistics. */
static tw_link_tx send_packet(tw_link* L, const tw_pending* e) {
    tw_link_tx tx;
    const double z = draw_truncated_normal(L);
    const double u = draw_uniform(L);
    const double delay = L->delay_ns + L->jitter_ns * z;
    const int64_t delay_ns = delay > 0.0 ? (int64_t)llrint(delay) : 0;
    int lost;
    double delay_ms, dev, index;

    if (L->independent) {
        lost = u < L->p;
    } else if (L->bad) {
        lost = u >= L->r; /* stays bad with probability 1 - r */
    } else {
        lost = u < L->q; /* enters bad with probability q */
    }

    L->sent++;
    delay_ms = (double)delay_ns / (double)TW_LINK_NS_PER_MS;
    dev = delay_ms - L->delay_mean_ms;
    L->delay_mean_ms += dev / (double)L->sent;
    L->delay_m2 += dev * (delay_ms - L->delay_mean_ms);
    index = floor((delay_ms - L->hist_lo_ms) / TW_LINK_HISTOGRAM_BIN_MS);
    if (index < 0.0) {
        index = 0.0;
    } else if (index > (double)(L->hist_bins - 1)) {
        index = (double)(L->hist_bins - 1);
    }
    L->hist[(size_t)index]++;

    if (lost) {
        L->lost++;
        if (!L->bad) {
            L->bursts++;
        }
    }
    L->bad = lost;

    tx.seq = e->seq;
    tx.t_sample_ns = e->t_sample_ns;
    tx.t_send_ns = e->tick_ns;
    tx.lost = lost;
    tx.due_ns = lost ? TW_LINK_NO_DUE : e->tick_ns + delay_ns;
    tx.slot = e->slot;
    return tx;
}

size_t tw_link_advance(tw_link* link, int64_t t_ns, tw_link_tx* out, size_t cap) {
    size_t n = 0;
    tw_link* L = link;
    if (L == NULL) {
        return 0;
    }
    for (;;) {
        size_t first = L->n_pending;
        for (size_t i = 0; i < L->n_pending; i++) {
            if (first == L->n_pending || L->pending[i].tick_ns < L->pending[first].tick_ns) {
                first = i;
            }
        }
        if (first == L->n_pending || L->pending[first].tick_ns > t_ns) {
            break;
        }
        if (out == NULL || n >= cap) {
            return n; /* more to send: the caller calls again */
        }
        out[n++] = send_packet(L, &L->pending[first]);
        L->last_tick_ns = L->pending[first].tick_ns;
        L->has_last_tick = 1;
        L->next_tick_ns = L->last_tick_ns + L->period_ns;
        drop_pending(L, first);
    }
    if (L->next_tick_ns <= t_ns) { /* the empty ticks up to the last one <= t_ns */
        const int64_t period = L->period_ns;
        L->last_tick_ns = L->next_tick_ns + ((t_ns - L->next_tick_ns) / period) * period;
        L->has_last_tick = 1;
        L->next_tick_ns = L->last_tick_ns + period;
    }
    return n;
}

int tw_link_accept(tw_link* link, const tw_link_tx* tx, int* delivered) {
    if (link == NULL || tx == NULL) {
        return TW_LINK_E_NULL;
    }
    if (tx->lost) {
        return TW_LINK_E_LOST;
    }
    if (link->has_accepted && tx->t_sample_ns <= link->newest_accepted_ns) {
        link->stale++;
        if (delivered != NULL) {
            *delivered = 0;
        }
        return TW_LINK_OK;
    }
    link->has_accepted = 1;
    link->newest_accepted_ns = tx->t_sample_ns;
    link->delivered++;
    if (delivered != NULL) {
        *delivered = 1;
    }
    return TW_LINK_OK;
}

int tw_link_get_stats(const tw_link* link, tw_link_stats* out) {
    if (link == NULL || out == NULL) {
        return TW_LINK_E_NULL;
    }
    out->offered = link->offered;
    out->sent = link->sent;
    out->thinned = link->thinned;
    out->late = link->late;
    out->lost = link->lost;
    out->delivered = link->delivered;
    out->stale = link->stale;
    out->loss_bursts = link->bursts;
    out->mean_burst_length = link->bursts ? (double)link->lost / (double)link->bursts : NAN;
    out->delay_mean_ms = link->sent ? link->delay_mean_ms : NAN;
    out->delay_std_ms = link->sent ? sqrt(link->delay_m2 / (double)link->sent) : NAN;
    out->hist_lo_ms = link->hist_lo_ms;
    out->hist_bin_ms = TW_LINK_HISTOGRAM_BIN_MS;
    out->hist_bins = (uint64_t)link->hist_bins;
    return TW_LINK_OK;
}

size_t tw_link_histogram(const tw_link* link, uint64_t* counts, size_t cap) {
    if (link == NULL) {
        return 0;
    }
    if (counts != NULL) {
        const size_t n = cap < link->hist_bins ? cap : link->hist_bins;
        memcpy(counts, link->hist, n * sizeof(uint64_t));
    }
    return link->hist_bins;
}

size_t tw_link_pending(const tw_link* link) {
    return link == NULL ? 0 : link->n_pending;
}

/* ---- vector channel face ----------------------------------------------------------- */

static void channel_clear(tw_channel* ch) {
    ch->n_flight = 0;
    ch->n_free_rows = TW_LINK_MAX_PENDING;
    for (size_t i = 0; i < TW_LINK_MAX_PENDING; i++) {
        ch->free_rows[i] = TW_LINK_MAX_PENDING - 1 - i;
    }
    memset(ch->held, 0, sizeof ch->held);
    ch->valid = 0;
    ch->held_t_sample_ns = 0;
    ch->steps = 0;
    ch->n_last_tx = 0;
}

tw_channel* tw_channel_new(const tw_link_params* p, uint64_t seed, char* msg, size_t msg_len) {
    tw_channel* ch;
    size_t rows;
    if (p == NULL) {
        fail(msg, msg_len, TW_LINK_E_NULL, "params: NULL");
        return NULL;
    }
    if (p->width < 1) {
        fail(msg, msg_len, TW_LINK_E_WIDTH, "width: must be >= 1 for a channel, got %u",
             (unsigned)p->width);
        return NULL;
    }
    if (tw_link_check_params(p, msg, msg_len) != TW_LINK_OK) {
        return NULL;
    }
    ch = (tw_channel*)calloc(1, sizeof *ch);
    if (ch == NULL) {
        fail(msg, msg_len, TW_LINK_E_NOMEM, "out of memory");
        return NULL;
    }
    rows = (size_t)TW_LINK_MAX_PENDING * p->width;
    ch->width = p->width;
    ch->pending_val = (double*)calloc(rows, sizeof(double));
    ch->flight_val = (double*)calloc(rows, sizeof(double));
    if (ch->pending_val == NULL || ch->flight_val == NULL ||
        link_init(&ch->link, p, seed, msg, msg_len) != TW_LINK_OK) {
        if (ch->pending_val == NULL || ch->flight_val == NULL) {
            fail(msg, msg_len, TW_LINK_E_NOMEM, "out of memory");
        }
        free(ch->link.hist);
        free(ch->pending_val);
        free(ch->flight_val);
        free(ch);
        return NULL;
    }
    channel_clear(ch);
    return ch;
}

void tw_channel_free(tw_channel* ch) {
    if (ch != NULL) {
        free(ch->link.hist);
        free(ch->pending_val);
        free(ch->flight_val);
        free(ch);
    }
}

int tw_channel_reset(tw_channel* ch, uint64_t seed) {
    if (ch == NULL) {
        return TW_LINK_E_NULL;
    }
    channel_clear(ch);
    return init_state(&ch->link, seed);
}

int tw_channel_set_params(tw_channel* ch, const tw_link_params* p, char* msg, size_t msg_len) {
    int status;
    if (ch == NULL || p == NULL) {
        return fail(msg, msg_len, TW_LINK_E_NULL, "channel or params: NULL");
    }
    if (p->width != ch->width) {
        return fail(msg, msg_len, TW_LINK_E_WIDTH,
                    "width: a channel's width cannot change (%u), got %u",
                    (unsigned)ch->width, (unsigned)p->width);
    }
    status = tw_link_check_params(p, msg, msg_len);
    if (status != TW_LINK_OK) {
        return status;
    }
    if ((double)ch->n_flight + flight_bound(p) > (double)TW_LINK_MAX_PENDING) {
        return fail(msg, msg_len, TW_LINK_E_BUFFER,
                    "delay_ms: delay beyond the buffer: %zu vectors in flight plus up to %.0f "
                    "more at delay_ms + 3*jitter_ms = %.15g ms exceed TW_LINK_MAX_PENDING = %d",
                    ch->n_flight, flight_bound(p),
                    p->delay_ms + TW_LINK_TRUNCATION_SIGMAS * p->jitter_ms, TW_LINK_MAX_PENDING);
    }
    return link_set_params(&ch->link, p, msg, msg_len);
}

/** Put the sent vectors of tx[0..n) in flight (the lost ones only count as decisions). */
static int channel_fly(tw_channel* ch, const tw_link_tx* tx, size_t n) {
    int status = TW_LINK_OK;
    const size_t w = ch->width;
    for (size_t i = 0; i < n; i++) {
        if (ch->n_last_tx < TW_CHANNEL_TX_CHUNK) {
            ch->last_tx[ch->n_last_tx] = tx[i];
        }
        ch->n_last_tx++;
        if (tx[i].lost) {
            continue;
        }
        if (ch->n_flight == TW_LINK_MAX_PENDING) {
            status = TW_LINK_E_OVERFLOW;
            continue;
        }
        {
            tw_flight* f = &ch->flight[ch->n_flight++];
            f->tx = tx[i];
            f->row = ch->free_rows[--ch->n_free_rows];
            memcpy(&ch->flight_val[f->row * w], &ch->pending_val[(size_t)tx[i].slot * w],
                   w * sizeof(double));
        }
    }
    return status;
}

/** Deliver, in order of due time, every vector due at or before t_out_ns. */
static void channel_deliver(tw_channel* ch, int64_t t_out_ns) {
    const size_t w = ch->width;
    for (;;) {
        size_t first = ch->n_flight;
        for (size_t i = 0; i < ch->n_flight; i++) {
            const tw_link_tx* a = &ch->flight[i].tx;
            if (a->due_ns > t_out_ns) {
                continue;
            }
            if (first == ch->n_flight) {
                first = i;
                continue;
            }
            {
                const tw_link_tx* b = &ch->flight[first].tx;
                if (a->due_ns < b->due_ns ||
                    (a->due_ns == b->due_ns && a->t_send_ns < b->t_send_ns)) {
                    first = i;
                }
            }
        }
        if (first == ch->n_flight) {
            return;
        }
        {
            tw_flight* f = &ch->flight[first];
            int delivered = 0;
            tw_link_accept(&ch->link, &f->tx, &delivered);
            if (delivered) {
                memcpy(ch->held, &ch->flight_val[f->row * w], w * sizeof(double));
                ch->valid = 1;
                ch->held_t_sample_ns = f->tx.t_sample_ns;
            }
            ch->free_rows[ch->n_free_rows++] = f->row;
            *f = ch->flight[--ch->n_flight];
        }
    }
}

int tw_channel_step(tw_channel* ch, int64_t t_ns, int64_t h_ns, const double* u, double* y,
                    int* valid, double* age_s) {
    int status = TW_LINK_OK;
    uint32_t slot = TW_NO_SLOT;
    tw_link_tx chunk[TW_CHANNEL_TX_CHUNK];
    size_t n;
    if (ch == NULL || u == NULL) {
        return TW_LINK_E_NULL;
    }
    if (h_ns < 0) {
        return TW_LINK_E_ARG;
    }
    /* 1. sample, then every tick <= t_ns */
    if (link_offer(&ch->link, ch->steps, t_ns, &slot) != TW_LINK_OK) {
        status = TW_LINK_E_OVERFLOW;
    } else if (slot != TW_NO_SLOT) {
        memcpy(&ch->pending_val[(size_t)slot * ch->width], u, ch->width * sizeof(double));
    }
    ch->steps++;
    ch->n_last_tx = 0;
    do {
        n = tw_link_advance(&ch->link, t_ns, chunk, TW_CHANNEL_TX_CHUNK);
        if (channel_fly(ch, chunk, n) != TW_LINK_OK) {
            status = TW_LINK_E_OVERFLOW;
        }
    } while (n == TW_CHANNEL_TX_CHUNK);
    /* 2. deliveries up to the end of the step; 3. outputs */
    channel_deliver(ch, t_ns + h_ns);
    if (y != NULL) {
        memcpy(y, ch->held, ch->width * sizeof(double));
    }
    if (valid != NULL) {
        *valid = ch->valid;
    }
    if (age_s != NULL) {
        *age_s = ch->valid ? (double)(t_ns + h_ns - ch->held_t_sample_ns) / (double)TW_LINK_NS_PER_S
                           : 0.0;
    }
    return status;
}

int tw_channel_step_s(tw_channel* ch, double t_s, double h_s, const double* u, double* y,
                      int* valid, double* age_s) {
    const double t_ns = nearbyint(t_s * (double)TW_LINK_NS_PER_S);
    const double h_ns = nearbyint(h_s * (double)TW_LINK_NS_PER_S);
    const double limit = (double)INT64_MAX / 2.0;
    if (!isfinite(t_ns) || !isfinite(h_ns) || fabs(t_ns) > limit || fabs(h_ns) > limit) {
        return TW_LINK_E_ARG;
    }
    return tw_channel_step(ch, (int64_t)t_ns, (int64_t)h_ns, u, y, valid, age_s);
}

int tw_channel_run(tw_channel* ch, int64_t t0_ns, int64_t h_ns, size_t n_steps, const double* u,
                   double* y, int* valid, double* age_s) {
    if (ch == NULL || (u == NULL && n_steps > 0)) {
        return TW_LINK_E_NULL;
    }
    for (size_t k = 0; k < n_steps; k++) {
        const size_t row = k * ch->width;
        const int status = tw_channel_step(ch, t0_ns + (int64_t)k * h_ns, h_ns, &u[row],
                                           y == NULL ? NULL : &y[row],
                                           valid == NULL ? NULL : &valid[k],
                                           age_s == NULL ? NULL : &age_s[k]);
        if (status != TW_LINK_OK) {
            return status;
        }
    }
    return TW_LINK_OK;
}

size_t tw_channel_last_tx(const tw_channel* ch, tw_link_tx* out, size_t cap) {
    size_t n;
    if (ch == NULL) {
        return 0;
    }
    n = ch->n_last_tx < TW_CHANNEL_TX_CHUNK ? ch->n_last_tx : TW_CHANNEL_TX_CHUNK;
    if (out != NULL) {
        memcpy(out, ch->last_tx, (cap < n ? cap : n) * sizeof(tw_link_tx));
    }
    return ch->n_last_tx;
}

int tw_channel_get_stats(const tw_channel* ch, tw_link_stats* out) {
    if (ch == NULL) {
        return TW_LINK_E_NULL;
    }
    return tw_link_get_stats(&ch->link, out);
}

size_t tw_channel_histogram(const tw_channel* ch, uint64_t* counts, size_t cap) {
    return ch == NULL ? 0 : tw_link_histogram(&ch->link, counts, cap);
}

size_t tw_channel_in_flight(const tw_channel* ch) {
    return ch == NULL ? 0 : ch->n_flight;
}

uint32_t tw_channel_width(const tw_channel* ch) {
    return ch == NULL ? 0 : ch->width;
}
