/* Packs frames with the cantools-generated C and protects them with dbc/c/abs_e2e.c.
 *
 * stdin, one frame per line:  <frame_id> <data_id or -1> <n> <raw_0> .. <raw_n-1>
 * stdout, one line per frame: the packed bytes as lowercase hex (empty line on error).
 * pack_dispatch() is generated per DBC by tests/test_c_codegen.py from the cantools names.
 */
#include <inttypes.h>
#include <stdio.h>

#include "abs_e2e.h"

#define MAX_SIGNALS 64

int pack_dispatch(uint32_t frame_id, const int64_t *raw, int n, uint8_t *out, size_t *len);

int main(void)
{
    uint32_t frame_id;
    long data_id;
    int n;
    while (scanf("%" SCNu32 " %ld %d", &frame_id, &data_id, &n) == 3) {
        int64_t raw[MAX_SIGNALS];
        uint8_t out[8] = {0};
        size_t len = 0u;
        size_t i;
        int k;
        if (n < 0 || n > MAX_SIGNALS) {
            return 2;
        }
        for (k = 0; k < n; k++) {
            if (scanf("%" SCNd64, &raw[k]) != 1) {
                return 2;
            }
        }
        if (pack_dispatch(frame_id, raw, n, out, &len) < 0) {
            printf("\n");
            continue;
        }
        if (data_id >= 0) {
            /* raw[1] is the alive counter chosen by the Python side. */
            abs_e2e_p11_protect(out, len, (uint16_t)data_id, (uint8_t)raw[1]);
        }
        for (i = 0u; i < len; i++) {
            printf("%02x", out[i]);
        }
        printf("\n");
    }
    return 0;
}
