/* fuzz_replay.c — replay corpus files (directories given as arguments) through the C decoder
 * and the rig logic with the property of fuzz_one.h; prints the totals. `make fuzz-replay`.
 * Exits non-zero if a directory cannot be read; a property failure aborts (crash = fail).
 * Must not modify the corpus or skip an input it could read. */
#include "fuzz_one.h"
#include <dirent.h>
#include <stdio.h>
#include <string.h>

int main(int argc, char **argv)
{
    static uint8_t buf[1 << 20];
    fuzz_totals_t tot = {0};
    for (int a = 1; a < argc; a++) {
        DIR *dir = opendir(argv[a]);
        if (!dir) { perror(argv[a]); return 2; }
        unsigned long before = tot.inputs;
        struct dirent *e;
        while ((e = readdir(dir))) {
            if (e->d_name[0] == '.') continue;
            char path[4096];
            snprintf(path, sizeof path, "%s/%s", argv[a], e->d_name);
            FILE *f = fopen(path, "rb");
            if (!f) continue;
            size_t n = fread(buf, 1, sizeof buf, f);
            fclose(f);
            fuzz_one(buf, n, &tot);
        }
        closedir(dir);
        printf("%s: %lu inputs\n", argv[a], tot.inputs - before);
    }
    printf("replayed %lu inputs, %lu bytes: %lu messages, %lu CRC errors, %lu malformed, %lu ignored (unknown type), %lu dropped (seq gaps); no property failed\n",
           tot.inputs, tot.bytes, tot.msgs, tot.crc, tot.malformed, tot.ignored, tot.dropped);
    return 0;
}
