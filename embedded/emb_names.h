/* emb_names.h - the mechanism's names by token pasting, for check.c and size_main.c: M(sigma) is <m>_sigma.
 *
 * Built with -DMECH=<m> (rpdr by default) and -I the mechanism's generated folder; includes <m>.h.
 */
#ifndef EMB_NAMES_H
#define EMB_NAMES_H

#ifndef MECH
#define MECH rpdr
#endif
#define PASTE2(a, b) a##_##b
#define PASTE(a, b) PASTE2(a, b)
#define M(x) PASTE(MECH, x)
#define STR2(x) #x
#define STR(x) STR2(x)
#include STR(MECH.h)

#endif
