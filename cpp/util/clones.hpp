// FIELDPLAN_CLONES: a function compiled twice, for AVX2 machines (four double lanes per instruction)
// and for any x86-64, the clone chosen when the library loads. Without FMA contraction
// (-ffp-contract=off) both clones give the same bits. Off under AddressSanitizer, which does not
// instrument the resolver.
#pragma once

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__SANITIZE_ADDRESS__)
#define FIELDPLAN_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define FIELDPLAN_CLONES
#endif
