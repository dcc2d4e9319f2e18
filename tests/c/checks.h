/*
 * checks.h - the checked calls of every entry point, shared by the harness (harness*.c) and fuzz.c.
 *
 * Each checked_* / probe_* function calls entry points with NaN-prefilled
 * outputs and checks, after every call:
 *   - the status is in the documented set for that entry point;
 *   - on statuses 1..7 every (non-NULL) output is exactly 0;
 *   - no output is ever NaN or infinite;
 *   - a refused input (NaN, infinite or beyond +-INPUT_LIMIT) gives NONFINITE_INPUT;
 *   - the documented relations between entry points (sigma = sigma_from(NULL),
 *     model's g = gravity, det below DET_TOL iff NEAR_SINGULAR, batch rows =
 *     single calls, the state kept on a refused controller sample or a failed
 *     plant step, safe actions, saturation, ...).
 *
 * The includer defines check_hook() (count, or abort for libFuzzer) and may
 * read the context (ctx_*) to print the failing inputs.
 *
 * The checks come in three headers by kind; include this one for all of them:
 *   checks_core.h     CHECK, the context of the current call, status and output checks;
 *   checks_model.h    the reduced model: every single-row entry point, and every *_batch;
 *   checks_control.h  friction, the controller, the plant, and simulate.
 */
#ifndef CCGEN_TESTS_C_CHECKS_H
#define CCGEN_TESTS_C_CHECKS_H

#include "checks_core.h"
#include "checks_model.h"
#include "checks_control.h"

#endif /* CCGEN_TESTS_C_CHECKS_H */
