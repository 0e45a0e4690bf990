/* Force-included (-include) when coordsim builds an FMU binary on Linux/glibc.
 *
 * glibc 2.29 added new versions of exp, log, pow, exp2 and log2 (and 2.27 of expf, logf,
 * powf, exp2f, log2f); a binary linked on a newer system then needs GLIBC_2.29 and does not
 * load on older distributions. The directives below bind the references to the original
 * versions (GLIBC_2.2.5 on x86-64, GLIBC_2.17 on aarch64), present in every glibc >= 2.17:
 * same functions, same results to the last bit for the double versions used by the model.
 * Not part of the FMU's sources/: a build on the target platform needs no such care.
 */
#ifndef CS_GLIBC_COMPAT_H
#define CS_GLIBC_COMPAT_H
#if defined(__linux__)
#include <features.h> /* defines __GLIBC__ on glibc (not on musl) */
#endif
#if defined(__GLIBC__)
#if defined(__x86_64__)
#define CS_GLIBC_OLD "GLIBC_2.2.5"
#elif defined(__aarch64__)
#define CS_GLIBC_OLD "GLIBC_2.17"
#endif
#ifdef CS_GLIBC_OLD
__asm__(".symver exp,exp@" CS_GLIBC_OLD);
__asm__(".symver log,log@" CS_GLIBC_OLD);
__asm__(".symver pow,pow@" CS_GLIBC_OLD);
__asm__(".symver exp2,exp2@" CS_GLIBC_OLD);
__asm__(".symver log2,log2@" CS_GLIBC_OLD);
__asm__(".symver expf,expf@" CS_GLIBC_OLD);
__asm__(".symver logf,logf@" CS_GLIBC_OLD);
__asm__(".symver powf,powf@" CS_GLIBC_OLD);
__asm__(".symver exp2f,exp2f@" CS_GLIBC_OLD);
__asm__(".symver log2f,log2f@" CS_GLIBC_OLD);
#endif
#endif
#endif
