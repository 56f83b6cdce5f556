/*
 * tw_link_bench.c -- benchmark loops of the link model, run entirely in C so that
 * tests/benchmarks/bench_link.py can put the cost of the model next to the cost of a call
 * through ctypes. Not part of the model; compiled into the same library by
 * fmus/link_model.py.
 */
#include "tw_link.h"

/** Transmissions collected per advance call. */
#define TW_BENCH_TX_CHUNK 8

int64_t tw_link_bench_packet(tw_link* link, uint64_t n, int64_t step_ns) {
    tw_link_tx out[TW_BENCH_TX_CHUNK];
    int64_t checksum = 0;
    for (uint64_t i = 0; i < n; i++) {
        const int64_t t_ns = (int64_t)i * step_ns;
        size_t k;
        tw_link_offer(link, (int64_t)i, t_ns);
        do {
            k = tw_link_advance(link, t_ns, out, TW_BENCH_TX_CHUNK);
            for (size_t j = 0; j < k; j++) {
                checksum += out[j].lost ? 1 : out[j].due_ns;
            }
        } while (k == TW_BENCH_TX_CHUNK);
    }
    return checksum;
}

int64_t tw_channel_bench_step(tw_channel* ch, uint64_t n, int64_t step_ns) {
    double u[TW_LINK_MAX_WIDTH];
    double y[TW_LINK_MAX_WIDTH];
    const uint32_t width = tw_channel_width(ch);
    int64_t checksum = 0;
    for (uint64_t i = 0; i < n; i++) {
        int valid = 0;
        double age_s = 0.0;
        for (uint32_t j = 0; j < width; j++) {
            u[j] = (double)(i + j);
        }
        tw_channel_step(ch, (int64_t)i * step_ns, step_ns, u, y, &valid, &age_s);
        checksum += valid;
    }
    return checksum;
}
