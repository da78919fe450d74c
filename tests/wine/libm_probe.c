/*
 * libm_probe.c - prints the IEEE-754 bits of cbrt, exp, sin and cos over
 * 20,000 arguments each, so that run_wine_test.py can say how often the C
 * maths library of each platform (glibc on Linux; mingw-w64's and msvcrt's
 * under Windows) rounds differently. The FMU's Rust code calls these
 * functions from the platform's C library, so such differences are the
 * expected cause of non-bitwise results between linux64 and win64.
 */
#define __USE_MINGW_ANSI_STDIO 1
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

int main(void)
{
    static const char *names[] = {"cbrt", "exp", "sin", "cos"};
    for (int f = 0; f < 4; f++) {
        volatile double x = 1e-3; /* volatile: no constant folding by the compiler */
        for (int i = 0; i < 20000; i++) {
            x *= 1.000731;
            double y = f == 0 ? cbrt(x) : f == 1 ? exp(-x * 1e-3) : f == 2 ? sin(x * 1e-4) : cos(x * 1e-4);
            uint64_t u;
            memcpy(&u, &y, sizeof u);
            printf("%s %016llx\n", names[f], (unsigned long long)u);
        }
    }
    return 0;
}
