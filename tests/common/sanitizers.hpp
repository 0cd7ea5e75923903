// VSPLAN_TEST_UNDER_ASAN: 1 when this unit is built with AddressSanitizer (GCC defines
// __SANITIZE_ADDRESS__, Clang reports it through __has_feature), for tests that interpose
// malloc, which ASan owns.
#pragma once

#if defined(__SANITIZE_ADDRESS__)
#define VSPLAN_TEST_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define VSPLAN_TEST_UNDER_ASAN 1
#endif
#endif
#ifndef VSPLAN_TEST_UNDER_ASAN
#define VSPLAN_TEST_UNDER_ASAN 0
#endif
