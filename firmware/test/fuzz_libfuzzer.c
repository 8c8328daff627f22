/* fuzz_libfuzzer.c — libFuzzer entry for the C decoder and rig logic (`make fuzz`, clang
 * -fsanitize=fuzzer,address,undefined). The property is fuzz_one.h's. Must not let state
 * kept between inputs change a run (the totals are only counted; the rig is re-initialised). */
#include "fuzz_one.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t n);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t n)
{
    static fuzz_totals_t tot;
    fuzz_one(data, n, &tot);
    return 0;
}
