/* mujoco_api.h: MuJoCo's C API, included once for the plant's files.
 *
 * MuJoCo's headers use C11 (unnamed unions) and stray semicolons that -Wpedantic reports; they
 * are not the project's code, so those warnings are silenced for them alone.
 */
#ifndef QMJ_MUJOCO_API_H
#define QMJ_MUJOCO_API_H

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
#endif
#include <mujoco/mujoco.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#endif
