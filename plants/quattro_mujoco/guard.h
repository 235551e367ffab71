/* guard.h: MuJoCo's errors and warnings as FMI statuses, at one boundary.
 *
 * Left alone, MuJoCo reports an error by writing MUJOCO_LOG.TXT into the
 * importer's working directory and calling exit(), which would end the host
 * process (a master, a Simulink session, a HIL rig). Around every block of
 * MuJoCo calls the plant installs handlers (mju_user_error, mju_user_warning)
 * that record the message and, for an error, jump back out of MuJoCo with
 * longjmp; the block then returns an error status with the message, and the
 * handlers the process had before (for example the Python bindings') are put
 * back. MuJoCo's handlers are process-wide: two instances stepping in two
 * threads at once would share them (the master steps one at a time).
 *
 *     mj_guard g;
 *     if (GUARD_BEGIN(&g)) {
 *         ... MuJoCo calls ...
 *     }
 *     if (guard_end(&g, x, fn) != FC_OK) return FC_ERROR;   // error logged, instance failed
 */
#ifndef QMJ_GUARD_H
#define QMJ_GUARD_H

#include <setjmp.h>

#include "fmucore.h"

typedef struct mj_guard {
    jmp_buf jump;
    int failed;
    char error[512];
    char warning[512];
    void (*previous_error)(const char *);
    void (*previous_warning)(const char *);
    struct mj_guard *outer;
} mj_guard;

/* install the handlers; true on the way in, false after an error jumped back */
#define GUARD_BEGIN(g) (guard_enter(g), setjmp((g)->jump) == 0)

void guard_enter(mj_guard *g);
/* put the handlers back; log what MuJoCo said; FC_ERROR (and the instance failed) after an error */
fc_status guard_end(mj_guard *g, fc_instance *x, const char *fn);

#endif
