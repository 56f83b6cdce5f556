/*
 * tw_link.h -- the telewalk link model: one direction of one key of the emulated
 * intercontinental link (DESIGN.md section 5; the paper's Sec. V-A: samples at 50 Hz,
 * about 280 ms round trip, i.e. about 140 ms one way, and < 1 % loss).
 *
 * ONE model, TWO faces:
 *
 *   - the PACKET FACE (tw_link_*): a sequence number and a sample time in; lost, or the
 *     due time at the receiver, out. The network site applies it to every message it
 *     carries (sides/network/link.py binds it through fmus/link_model.py).
 *   - the VECTOR CHANNEL FACE (tw_channel_*): a vector u of N doubles in at each
 *     communication step; the delayed vector y, a valid flag and the age of the data
 *     out (for FMI tools). A channel is a packet face plus a store of the vectors in
 *     flight, so the two faces make the SAME decisions (lost / due time) for the same
 *     seed and the same sequence of samples.
 *
 * Plain C99, libc + libm only, no global state: every instance lives in a struct the
 * caller obtains from tw_link_new / tw_channel_new (the only allocations; stepping never
 * allocates). All times are integer nanoseconds (int64_t) unless a name ends in _s/_ms.
 *
 * THE MODEL (identical for both faces)
 *
 * Rate. The sender ticks at T_n = n*P, P = round(1e9 / rate_hz) ns (round half to even,
 *   P >= 1), n = 0, 1, 2, ... (tick 0 at t = 0). At tick T_n the newest sample offered
 *   with t_sample in (T_{n-1}, T_n] (for n = 0: t_sample <= 0) is sent with t_send = T_n;
 *   the older samples of that period are dropped as "thinned". A tick with no new sample
 *   sends nothing. A sample offered late (t_sample <= a tick already run) goes to the
 *   next tick to run and is counted as "late". Among samples with equal t_sample the one
 *   offered last counts as newest. tw_link_set_params keeps the tick phase: the ticks
 *   continue from the last tick run T_last as T_last + P', T_last + 2P', ... (before any
 *   tick ran: 0, P', 2P', ...).
 *   Implementation: each offered sample is assigned at once to the tick that will carry
 *   it (the first tick >= t_sample, or the next tick to run if that is later) and the
 *   sender keeps one slot per scheduled tick holding the newest sample so far, so the
 *   buffer holds one entry per distinct future tick, not one per sample. A rate change
 *   re-assigns the waiting samples to the new ticks (when two waiting samples then share
 *   a tick, the older is thinned); a sample thinned before the change stays thinned.
 *
 * Delay. due = t_send + max(0, round(1e6*(d + s*z))) ns, d = delay_ms, s = jitter_ms,
 *   z ~ N(0, 1) truncated to [-3, 3], by the INVERSE CDF (no rejection, so exactly one
 *   draw per packet): z = Phi^-1(Phi(-3) + v*(Phi(3) - Phi(-3))), v = (k + 1/2)/2^53 with
 *   k the top 53 bits of one draw of the delay stream, Phi^-1 by Wichura's AS241
 *   (PPND16, relative error about 1e-16). The truncated normal has mean d and standard
 *   deviation s*sqrt(1 - 2*3*phi(3)/(2*Phi(3) - 1)) = 0.9866*s. One z is drawn for every
 *   SENT packet, lost or not, so the delay stream does not depend on the loss pattern.
 *
 * Loss. One uniform u = k/2^53 in [0, 1) is drawn from the loss stream for every SENT
 *   packet (also when p = 0). With long-run loss p and mean burst length L:
 *   - independent losses when p == 0 or L <= 1/(1 - p) (the mean burst length of
 *     independent Bernoulli losses; a scenario writes L = 1): lost iff u < p;
 *   - otherwise a Gilbert chain (Gilbert-Elliott with loss 0 in the good state and 1 in
 *     the bad one): per packet the chain moves, then decides; from good it enters bad
 *     iff u < q, from bad it leaves iff u < r, r = 1/L, q = p*r/(1 - p). Stationary
 *     P(bad) = q/(q + r) = p, geometric bursts of mean 1/r = L, lag-1 autocorrelation
 *     of the loss indicator rho = 1 - q - r.
 *   The chain starts good; in the independent case its state is whether the last packet
 *   was lost, so switching between the two cases through set_params stays consistent.
 *
 * Order policy. tw_link_accept is called for each non-lost transmission, in order of due
 *   time, when it is delivered; it refuses ("stale") one whose t_sample <= the t_sample
 *   of the newest one already accepted.
 *
 * Random streams. A xoshiro256** generator is seeded by splitmix64 from one uint64 seed
 *   (its four state words are the first four splitmix64 outputs); that is the DELAY
 *   stream; the LOSS stream is a copy advanced by xoshiro's jump() (2^128 steps), so the
 *   two never overlap. Each is consumed exactly once per sent packet, whatever the
 *   parameters, so a parameter change does not shift them; a run is bit-for-bit
 *   repeatable for one seed.
 *
 * Statistics: counters, Welford mean / population std of the delays of sent packets, a
 *   1 ms histogram of those delays with bins fixed at creation (bin i counts delays in
 *   [lo + i, lo + i + 1) ms, lo = floor(d - 3s), floor(d - 3s) .. ceil(d + 3s), values
 *   outside go to the first / last bin).
 */
#ifndef TW_LINK_H
#define TW_LINK_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Capacity of the fixed buffers: samples waiting for their tick (packet face) and
 *  vectors in flight (channel face). Override with -DTW_LINK_MAX_PENDING=... */
#ifndef TW_LINK_MAX_PENDING
#define TW_LINK_MAX_PENDING 1024
#endif

/** Largest channel width N of the vector face. */
#ifndef TW_LINK_MAX_WIDTH
#define TW_LINK_MAX_WIDTH 32
#endif

/** The jitter's normal is truncated at +-this many standard deviations. */
#define TW_LINK_TRUNCATION_SIGMAS 3.0
/** Smallest mean burst length (1: independent losses). */
#define TW_LINK_MIN_BURST_LENGTH 1.0
/** Width of one bin of the delay histogram, ms. */
#define TW_LINK_HISTOGRAM_BIN_MS 1.0
/** Nanoseconds per second / per millisecond. */
#define TW_LINK_NS_PER_S 1000000000LL
#define TW_LINK_NS_PER_MS 1000000LL
/** due_ns of a lost transmission. */
#define TW_LINK_NO_DUE INT64_MIN
/** Buffer size for the messages of the functions below (always enough). */
#define TW_LINK_MSG_LEN 256

/** Return codes. 0 is success; the parameter codes name the field at fault
 *  (tw_link_error_field gives its name). */
enum tw_link_status {
    TW_LINK_OK = 0,
    TW_LINK_E_RATE = 1,     /* rate_hz */
    TW_LINK_E_DELAY = 2,    /* delay_ms */
    TW_LINK_E_JITTER = 3,   /* jitter_ms */
    TW_LINK_E_LOSS = 4,     /* loss */
    TW_LINK_E_BURST = 5,    /* burst_length */
    TW_LINK_E_WIDTH = 6,    /* width */
    TW_LINK_E_BUFFER = 7,   /* delay_ms: delay beyond the buffer (channel face) */
    TW_LINK_E_NULL = 8,     /* a required pointer argument is NULL */
    TW_LINK_E_FULL = 9,     /* offer: every pending slot is taken */
    TW_LINK_E_LOST = 10,    /* accept: the transmission was lost */
    TW_LINK_E_ARG = 11,     /* another bad argument (negative step, width change ...) */
    TW_LINK_E_NOMEM = 12,   /* allocation failed (creation / reset only) */
    TW_LINK_E_OVERFLOW = 13 /* channel: more vectors in flight than the buffer holds */
};

/** Parameters of one direction of one key (see the model above). */
typedef struct tw_link_params {
    double rate_hz;      /* sender tick rate f > 0, round(1e9/f) >= 1 ns */
    double delay_ms;     /* mean one-way delay d >= 0 */
    double jitter_ms;    /* std s >= 0 of the normal truncated at +-3s, d - 3s >= 0 */
    double loss;         /* long-run loss probability p in [0, 1) */
    double burst_length; /* mean loss-burst length L >= 1 */
    uint32_t width;      /* channel width N in 1..TW_LINK_MAX_WIDTH; 0 = packet face only */
} tw_link_params;

/** One sample the sender put on the link. */
typedef struct tw_link_tx {
    int64_t seq;         /* the sample's own sequence number */
    int64_t t_sample_ns; /* sim time the sample was taken */
    int64_t t_send_ns;   /* the sender tick that carried it */
    int64_t due_ns;      /* arrival time at the receiver; TW_LINK_NO_DUE when lost */
    int32_t lost;        /* 1 when lost on the link */
    uint32_t slot;       /* internal: pending slot that held the sample (channel face) */
} tw_link_tx;

/** Snapshot of a link's statistics (the fields of Python's LinkStats). */
typedef struct tw_link_stats {
    uint64_t offered;         /* samples offered */
    uint64_t sent;            /* samples sent at a tick (= lost + not lost) */
    uint64_t thinned;         /* samples dropped because a newer one took their tick */
    uint64_t late;            /* samples offered with t_sample <= a tick already run */
    uint64_t lost;            /* sent samples lost */
    uint64_t delivered;       /* transmissions accept took */
    uint64_t stale;           /* transmissions accept refused as older than the newest */
    uint64_t loss_bursts;     /* maximal runs of consecutive lost packets */
    double mean_burst_length; /* lost / loss_bursts; NaN before the first loss */
    double delay_mean_ms;     /* mean delay of sent packets; NaN before the first send */
    double delay_std_ms;      /* population std of that delay; NaN before the first send */
    double hist_lo_ms;        /* lower edge of bin 0 */
    double hist_bin_ms;       /* bin width (TW_LINK_HISTOGRAM_BIN_MS) */
    uint64_t hist_bins;       /* number of bins */
} tw_link_stats;

typedef struct tw_link tw_link;
typedef struct tw_channel tw_channel;

/* ---- parameters ------------------------------------------------------------------ */

/**
 * Check every constraint of the model on *p: finite numbers; rate_hz > 0 with
 * round(1e9/rate_hz) >= 1; delay_ms >= 0; jitter_ms >= 0 with delay_ms - 3*jitter_ms
 * >= 0; loss in [0, 1); burst_length >= 1; width <= TW_LINK_MAX_WIDTH; and, for a
 * channel (width >= 1), that the vectors in flight fit the buffer:
 * floor(ceil((delay_ms + 3*jitter_ms)*1e6) / P) + 3 <= TW_LINK_MAX_PENDING ("delay beyond
 * the buffer"); the packet face keeps no vectors in flight and skips that check. Ranges
 * that keep the integer-ns arithmetic inside int64 are checked too: P <= 1e18 ns and
 * delay_ms + 3*jitter_ms <= 1e12 ms. Returns TW_LINK_OK or the code of the first field at fault and writes a
 * message naming it ("delay_ms: must be >= 0, got -1") into msg (if msg_len > 0).
 */
int tw_link_check_params(const tw_link_params* p, char* msg, size_t msg_len);

/** Name of the parameter field a status code is about ("delay_ms" ...), or NULL. */
const char* tw_link_error_field(int status);

/** A short description of a status code (never NULL). */
const char* tw_link_strerror(int status);

/** TW_LINK_MAX_PENDING and TW_LINK_MAX_WIDTH as compiled (for bindings). */
size_t tw_link_capacity(void);
uint32_t tw_link_max_width(void);

/* ---- packet face ----------------------------------------------------------------- */

/** A new link with *p (checked; p->width is ignored) seeded by `seed`; NULL on bad
 *  parameters or no memory, with the reason in msg. Free it with tw_link_free. */
tw_link* tw_link_new(const tw_link_params* p, uint64_t seed, char* msg, size_t msg_len);

/** Free a link (NULL is fine). */
void tw_link_free(tw_link* link);

/** Back to the state of tw_link_new with the current parameters and `seed`: streams,
 *  ticks, pending samples, chain state and statistics (the histogram bins are
 *  re-derived from the current parameters). */
int tw_link_reset(tw_link* link, uint64_t seed);

/** Change the parameters at run time (a scenario event). Keeps the loss-chain state,
 *  the random streams, the statistics, the histogram bins and the tick phase (next tick
 *  T_last + P'); waiting samples are re-assigned to the new ticks. On bad parameters
 *  nothing changes and the field's code is returned. */
int tw_link_set_params(tw_link* link, const tw_link_params* p, char* msg, size_t msg_len);

/** The current parameters. */
int tw_link_get_params(const tw_link* link, tw_link_params* out);

/** A sample `seq` taken at `t_sample_ns` became available at the sender.
 *  TW_LINK_E_FULL (nothing changes) when all TW_LINK_MAX_PENDING slots hold samples
 *  waiting for distinct future ticks. */
int tw_link_offer(tw_link* link, int64_t seq, int64_t t_sample_ns);

/**
 * Run every sender tick T_n <= t_ns not yet run, writing what they sent (lost ones
 * included) in tick order into out[0..cap). Returns the count; when it equals cap
 * there may be more: call again with the same t_ns. Each transmission takes a distinct
 * pending sample, so cap = TW_LINK_MAX_PENDING is always enough. Runs of empty ticks
 * are skipped arithmetically.
 */
size_t tw_link_advance(tw_link* link, int64_t t_ns, tw_link_tx* out, size_t cap);

/** Order policy at delivery: *delivered = 1 when tx is newer than every transmission
 *  accepted so far, else 0 (counted stale). TW_LINK_E_LOST when tx->lost. */
int tw_link_accept(tw_link* link, const tw_link_tx* tx, int* delivered);

/** Snapshot of the statistics. */
int tw_link_get_stats(const tw_link* link, tw_link_stats* out);

/** Copy up to cap histogram counts into counts; returns the number of bins. */
size_t tw_link_histogram(const tw_link* link, uint64_t* counts, size_t cap);

/** Number of samples waiting for their tick. */
size_t tw_link_pending(const tw_link* link);

/* ---- vector channel face --------------------------------------------------------- */

/** A new channel of width p->width (1..TW_LINK_MAX_WIDTH) on the model *p; NULL on bad
 *  parameters (the buffer check included) or no memory, with the reason in msg. */
tw_channel* tw_channel_new(const tw_link_params* p, uint64_t seed, char* msg, size_t msg_len);

/** Free a channel (NULL is fine). */
void tw_channel_free(tw_channel* ch);

/** Back to the state of tw_channel_new with the current parameters and `seed`. */
int tw_channel_reset(tw_channel* ch, uint64_t seed);

/** As tw_link_set_params; the width cannot change (TW_LINK_E_WIDTH), and the vectors
 *  already in flight plus those the new parameters can put in flight must fit the
 *  buffer (TW_LINK_E_BUFFER), so a step can never overflow it. */
int tw_channel_set_params(tw_channel* ch, const tw_link_params* p, char* msg, size_t msg_len);

/**
 * One communication step from t_ns to t_ns + h_ns (h_ns >= 0), with u[0..N) the input
 * at t_ns:
 *   1. the sample (seq k = number of steps so far, t_sample = t_ns, value u) is offered
 *      and every tick <= t_ns runs (rate thinning, delay, loss as above); sent, non-lost
 *      vectors go in flight;
 *   2. every vector in flight with due <= t_ns + h_ns is delivered, in order of due time
 *      (ties: earlier t_send first), through the order policy (stale ones dropped);
 *   3. outputs at t_ns + h_ns: y[0..N) = the newest delivered vector, held through
 *      losses and gaps; *valid = 1 once a vector was delivered, 0 before (y = 0 then);
 *      *age_s = (t_ns + h_ns - t_sample of y)/1e9, 0 while invalid.
 * Steps whose start times never decrease (any h, gaps allowed) never overflow the buffer
 * of vectors in flight (see tw_link_check_params); stepping back in time may, and then
 * returns TW_LINK_E_OVERFLOW (the vector is dropped, the outputs still written). y, valid
 * and age_s may be NULL.
 */
int tw_channel_step(tw_channel* ch, int64_t t_ns, int64_t h_ns, const double* u, double* y,
                    int* valid, double* age_s);

/** tw_channel_step with times in seconds (rounded to the nearest ns). */
int tw_channel_step_s(tw_channel* ch, double t_s, double h_s, const double* u, double* y,
                      int* valid, double* age_s);

/** n_steps contiguous steps t_k = t0_ns + k*h_ns, k = 0 .. n_steps-1, as tw_channel_step
 *  with row k of u (n_steps x N, row-major) and writing row k of y, valid[k], age_s[k]
 *  (any of the three may be NULL). Stops at and returns the first error. */
int tw_channel_run(tw_channel* ch, int64_t t0_ns, int64_t h_ns, size_t n_steps, const double* u,
                   double* y, int* valid, double* age_s);

/** The transmissions (packet-face decisions) of the last step, up to cap; returns
 *  their number (at most 2 for steps with non-decreasing times). */
size_t tw_channel_last_tx(const tw_channel* ch, tw_link_tx* out, size_t cap);

/** Statistics of the channel's link (delivered/stale count the channel's deliveries). */
int tw_channel_get_stats(const tw_channel* ch, tw_link_stats* out);

/** As tw_link_histogram, for the channel's link. */
size_t tw_channel_histogram(const tw_channel* ch, uint64_t* counts, size_t cap);

/** Number of vectors in flight (sent, not lost, not yet delivered). */
size_t tw_channel_in_flight(const tw_channel* ch);

/** The channel's width N. */
uint32_t tw_channel_width(const tw_channel* ch);

/* ---- benchmark loops (tw_link_bench.c) ------------------------------------------- */

/** n rounds of offer(i, i*step_ns) + advance(i*step_ns) on `link`, in C; returns a
 *  checksum of the due times so the loop cannot be optimized away. */
int64_t tw_link_bench_packet(tw_link* link, uint64_t n, int64_t step_ns);

/** n steps of width-N vectors (u[j] = i + j) at step_ns through `ch`, in C; returns a
 *  checksum of the valid flags. */
int64_t tw_channel_bench_step(tw_channel* ch, uint64_t n, int64_t step_ns);

#ifdef __cplusplus
}
#endif

#endif /* TW_LINK_H */
