/*
 * TEST-ONLY shim, never shipped in the FMU: a bcryptprimitives.dll for
 * Wine 8, which lacks it.
 *
 * Rust's standard library for x86_64-pc-windows-gnu imports ProcessPrng from
 * bcryptprimitives.dll (Windows 10 and later have it) to seed its random
 * state.  Under Wine 8 the FMU's DLL therefore fails to load.  The Wine test
 * (tests/wine/run_wine_test.py) builds this file with mingw-w64 and places the
 * DLL beside the test driver only; it forwards to SystemFunction036
 * (RtlGenRandom, advapi32), which Wine implements.
 */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T length)
{
    while (length > 0) {
        ULONG n = length > 0x40000000u ? 0x40000000u : (ULONG)length;
        if (!SystemFunction036(data, n))
            return FALSE;
        data += n;
        length -= n;
    }
    return TRUE;
}
