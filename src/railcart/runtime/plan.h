/* The native hot path of a railcart FMU: what the Python slave hands its wrapper.
 *
 * The Python slave (railcart.runtime.slave) owns one rc_plan per instance and
 * keeps it current at the end of every call it handles (Slave._publish): the
 * model's compiled context, its step/update/message functions and the arrays
 * that hold the model's inputs and outputs. The wrapper (railcart.fmi wrapper.c)
 * reads the plan's address once per Python object (hidden String "_plan") and,
 * while `active` is 1 and the instance is in step mode, serves fmi2SetReal /
 * fmi2SetInteger on inputs, fmi2DoStep and fmi2Get* on inputs and outputs from
 * these arrays without entering the interpreter. After such a call it sets
 * `dirty`; before it hands any other call to Python it reads "_plan" again,
 * which makes the slave take the values back (Slave._pull).
 *
 * Contract of the model functions (no Python, no allocation, no global state):
 *   step(ctx, t, h): advance by h from t with the inputs in `in` held;
 *       0: done, outputs written; 1: done, `message` describes events (logEvents);
 *       anything else: nothing changed, the wrapper lets Python redo the call
 *       (which then reports the error or discard with today's messages).
 *   update(ctx): outputs from the inputs (direct feedthrough; NULL: none);
 *       0: done; anything else: nothing written, Python redoes the set call.
 *   message(ctx): the text of the last step/update (may be NULL).
 * Mirrored by railcart.runtime.plan.Plan (ctypes); tests compare the offsets.
 */
#ifndef RAILCART_PLAN_H
#define RAILCART_PLAN_H

#include <stdint.h>

#define RC_PLAN_MAGIC 0x52436e70u /* "RCnp" */
#define RC_PLAN_VERSION 1u
#define RC_PLAN_MAX_IN 8
#define RC_PLAN_MAX_OUT 64

typedef int (*rc_plan_step_fn)(void *ctx, double t, double h);
typedef int (*rc_plan_update_fn)(void *ctx);
typedef const char *(*rc_plan_message_fn)(void *ctx);

typedef struct {
    uint32_t magic;    /* RC_PLAN_MAGIC */
    uint32_t version;  /* RC_PLAN_VERSION */
    uint32_t size;     /* sizeof(rc_plan) as the Python side laid it out */
    int32_t active;    /* Python: 1 while the wrapper may run the hot path */
    int32_t dirty;     /* wrapper: 1 after a native call changed in/out/t */
    int32_t n_in;      /* entries of in / in_vr */
    int32_t n_out;     /* entries of out / out_vr */
    int32_t reserved;
    double t;          /* time at the end of the last step (s) */
    void *ctx;
    rc_plan_step_fn step;
    rc_plan_update_fn update;
    rc_plan_message_fn message;
    double *in;        /* input values (Integer inputs as whole numbers) */
    double *out;       /* output values (Boolean outputs as 0 / 1) */
    uint32_t in_vr[RC_PLAN_MAX_IN];
    uint32_t out_vr[RC_PLAN_MAX_OUT];
} rc_plan;

#endif
