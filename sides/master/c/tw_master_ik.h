/* The master arms' damped least-squares step and joint servo (tw_master_ik.c). */
#ifndef TW_MASTER_IK_H
#define TW_MASTER_IK_H

/* Largest task rows and joints of one block (one arm: 6 and 7). */
#define TW_MAX_ROWS 6
#define TW_MAX_COLS 7

/* The step's settings and where its blocks are in the Jacobian (row-major, ld per row). */
typedef struct {
    int rows;       /* m: task rows of a block (3 position, 6 pose) */
    int cols;       /* n: joints of a block */
    int blocks;     /* independent blocks (arms) */
    int ld;         /* doubles per Jacobian row */
    int col0;       /* column of block 0's first joint */
    int block_rows; /* Jacobian rows from one block's first row to the next one's */
    double damping2;  /* lambda^2 */
    double null_gain; /* k */
    double max_step;  /* largest |dq| of a joint, rad (m) */
    double stall;     /* a joint this close to a limit is at it */
    double rank_tol2; /* pivots of the Cholesky factors are at least this */
    const double *lower, *upper, *rest; /* blocks * cols */
} tw_dls_t;

/* dq (blocks * cols) for the task (J, e) at q; returns 1 if q + dq comes within stall of a
 * limit (the caller clamps), else 0. */
int tw_dls_step(const tw_dls_t *s, const double *jac, const double *e, const double *q,
                double *dq);

/* The tracking tick: e -= J (q_des - q), then q_des <- clamp(q_des + dq); e and dq are
 * overwritten. Returns tw_dls_step's flag. */
int tw_track_step(const tw_dls_t *s, const double *jac, double *e, const double *q,
                  double *q_des, double *dq);

/* ctrl = clip(kp (q_des - q) - kd qd + bias, -limit, limit), n joints. */
void tw_servo(int n, const double *kp, const double *kd, const double *q_des, const double *q,
              const double *qd, const double *bias, const double *limit, double *ctrl);

#endif
