// Bad input must raise std::invalid_argument whose message names the input.
#pragma once

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace vsplan::test_support {

/// Runs f and expects std::invalid_argument with `word` (the input's name) in its message.
template <class F>
void expect_invalid(F&& f, const std::string& word) {
  try {
    f();
    ADD_FAILURE() << "expected std::invalid_argument naming " << word;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
  }
}

}  // namespace vsplan::test_support
