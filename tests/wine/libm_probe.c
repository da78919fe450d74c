/*
 * libm_probe.c - prints the IEEE-754 bits of the C maths functions the FMU
 * calls (cbrt, exp, sin, cos; expm1, tan, log2) over 20,000 arguments each,
 * so that the cross-platform tests can say how often the C maths library of
 * each platform rounds differently: run_wine_test.py (glibc on Linux;
 * mingw-w64's and msvcrt's under Windows) and tests/aarch64/run_qemu_test.py
 * (glibc for x86_64 and for aarch64). The FMU's Rust code calls these
 * functions from the platform's C library, so such differences are the
 * expected cause of non-bitwise results between platforms.
 *
 * The first four use the arguments they always had (exp(-x/1000) in
 * [-2.2, 0], sin and cos of x/10000 in [0, 0.22]); the last five span the
 * model's ranges: exp of [-40, 0] (the shear factor's e^-x), expm1 of
 * [-22, 0] (traction law 1), sin and cos of [-20, 20] rad (the heading),
 * tan of [0, 1.54] (the friction angle), log2 of [1e-3, 2.2e3].
 */
#define __USE_MINGW_ANSI_STDIO 1
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

int main(void)
{
    static const char *names[] = {"cbrt", "exp", "sin", "cos", "exp[-40,0]", "expm1", "sin[-20,20]",
                                  "cos[-20,20]", "tan", "log2"};
    for (int f = 0; f < 10; f++) {
        volatile double x = 1e-3; /* volatile: no constant folding by the compiler */
        for (int i = 0; i < 20000; i++) {
            x *= 1.000731; /* x runs from 1e-3 to 2.2e3 */
            double w = 20.0 * (2.0 * i / 19999.0 - 1.0), y;
            switch (f) {
            case 0: y = cbrt(x); break;
            case 1: y = exp(-x * 1e-3); break;
            case 2: y = sin(x * 1e-4); break;
            case 3: y = cos(x * 1e-4); break;
            case 4: y = exp(-x * 0.018); break;
            case 5: y = expm1(-x * 1e-2); break;
            case 6: y = sin(w + 1e-3 * x); break;
            case 7: y = cos(w + 1e-3 * x); break;
            case 8: y = tan(x * 7e-4); break;
            default: y = log2(x); break;
            }
            uint64_t u;
            memcpy(&u, &y, sizeof u);
            printf("%s %016llx\n", names[f], (unsigned long long)u);
        }
    }
    return 0;
}
