// Text for the engine's messages and files, once: numbers, quoted names, lists and the
// "did you mean" hint. Private to the engine's sources (format.cpp).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace vsplan::detail {

/// v in at most `digits` significant digits (printf's %g): numbers in messages.
std::string num(double v, int digits = 6);
/// The shortest decimal that reads back as v (Python's repr of a float): numbers in files.
std::string repr(double v);
/// The length of the valid UTF-8 sequence at s[i], or 0.
std::size_t utf8_length(const std::string& s, std::size_t i);
/// Text for a message: one line, valid UTF-8 (control characters and bad bytes as \xNN;
/// with quote_chars, \ and ' escaped too).
std::string escaped(const std::string& s, bool quote_chars);
/// A string as a one-line quoted literal: 'text'.
std::string quoted(const std::string& s);
/// A name from a file as it is when it needs no escape, else quoted: a message stays one line.
std::string printable(const std::string& s);
/// The items joined by `sep`.
std::string join(const std::vector<std::string>& v, const char* sep = ", ");
/// Ratcliff-Obershelp similarity of a and b in [0, 1] (difflib.SequenceMatcher.ratio without
/// its junk heuristics).
double similarity(const std::string& a, const std::string& b);
/// " (did you mean 'x'?)" for the closest option with similarity >= 0.5, else "".
std::string suggest(const std::string& name, const std::vector<std::string>& options);

}  // namespace vsplan::detail
