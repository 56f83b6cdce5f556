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

/* Largest number of blocks of a tracking tick (two arms). */
#define TW_MAX_BLOCKS 2

/* The arrays of one tracking tick (tw_track_step), fixed for the run. */
typedef struct {
    const tw_dls_t *dls;
    const double *jac;                   /* the Jacobian rows, as in tw_dls_step */
    const double *pos[TW_MAX_BLOCKS];    /* each block's end-effector position now (3) */
    const double *rot[TW_MAX_BLOCKS];    /* its rotation matrix, row-major (9) */
    const double *target;                /* per block: position (3), quaternion w,x,y,z (4) */
    double *e;                           /* the task error, written */
    const double *q;                     /* the actual joint values */
    double *q_des;                       /* the desired ones, advanced */
    double *dq;                          /* the step, written */
} tw_track_t;

/* The tracking tick: e = (x_t - x(q)) - J (q_des - q), with the rotation part
 * log(q_t (x) q(q)^*) when the blocks have 6 rows; then q_des <- clamp(q_des + dq).
 * Returns tw_dls_step's flag. */
int tw_track_step(const tw_track_t *t);

/* The arrays of the joint servo (tw_servo), fixed for the run; n joints. */
typedef struct {
    int n;
    const double *kp, *kd, *limit;
    const double *q_des, *q, *qd, *bias;
    double *ctrl;
} tw_servo_t;

/* ctrl = clip(kp (q_des - q) - kd qd + bias, -limit, limit). */
void tw_servo(const tw_servo_t *s);

/* Per block: position (3), quaternion w >= 0 (4), twist (6: linear, angular). */
#define TW_FRAME_SIZE 13

/* The handles' frames (tw_frames), fixed for the run. */
typedef struct {
    int blocks;
    int nv;                              /* columns of the Jacobian rows */
    const double *jac[TW_MAX_BLOCKS];    /* each handle's 6 x nv Jacobian rows */
    const double *pos[TW_MAX_BLOCKS];    /* its position (3) */
    const double *rot[TW_MAX_BLOCKS];    /* its rotation matrix, row-major (9) */
    const double *qvel;                  /* nv */
    double *out;                         /* blocks * TW_FRAME_SIZE */
} tw_frames_t;

/* out = per handle (p, q(R), J qvel). */
void tw_frames(const tw_frames_t *f);

/* The force/torque sensors of the handles (tw_wrenches), fixed for the run. */
typedef struct {
    int blocks;
    const double *force[TW_MAX_BLOCKS];     /* the sensor's force, site frame (3) */
    const double *torque[TW_MAX_BLOCKS];    /* its torque about the mount, site frame (3) */
    const double *mount_rot[TW_MAX_BLOCKS]; /* the sensor site's rotation matrix (9) */
    const double *mount[TW_MAX_BLOCKS];     /* the sensor site's position (3) */
    const double *grip[TW_MAX_BLOCKS];      /* the grip centre (3) */
    const double *com[TW_MAX_BLOCKS];       /* the handle body's centre of mass (3) */
    double weight[TW_MAX_BLOCKS][3];        /* the handle's weight m g (3) */
    double *out;                            /* per block: f (3), tau about the grip (3) */
} tw_wrenches_t;

/* out = per handle f = -R f_s - m g, tau = -R tau_s - (c - o) x m g - (h - o) x f. */
void tw_wrenches(const tw_wrenches_t *w);

#endif
