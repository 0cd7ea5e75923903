// Text for the engine's messages and files (detail/format.hpp).
#include "detail/format.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace vsplan::detail {

// The shortest decimal that reads back as v (Python's repr of a float).
std::string repr(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[40];
  for (int p = 1; p <= 17; ++p) {
    std::snprintf(buf, sizeof buf, "%.*g", p, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  std::string s = buf;
  if (s.find_first_of(".en") == std::string::npos) s += ".0";
  return s;
}

std::string num(double v, int digits) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

// The length of the valid UTF-8 sequence at s[i], or 0.
std::size_t utf8_length(const std::string& s, std::size_t i) {
  const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = b(i);
  std::size_t n = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
  if (n == 0 || i + n > s.size()) return 0;
  for (std::size_t k = 1; k < n; ++k)
    if ((b(i + k) & 0xC0) != 0x80) return 0;
  if (n == 2 && c < 0xC2) return 0;                                   // overlong
  if (n == 3 && c == 0xE0 && b(i + 1) < 0xA0) return 0;              // overlong
  if (n == 3 && c == 0xED && b(i + 1) >= 0xA0) return 0;             // surrogate
  if (n == 4 && ((c == 0xF0 && b(i + 1) < 0x90) || c > 0xF4 || (c == 0xF4 && b(i + 1) >= 0x90))) return 0;
  return n;
}

// Text for a message: one line, valid UTF-8 (control characters and bad bytes as \xNN).
std::string escaped(const std::string& s, bool quote_chars) {
  std::string out;
  for (std::size_t i = 0; i < s.size();) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    const std::size_t n = utf8_length(s, i);
    if (n == 1 && c >= 0x20 && c != 0x7f && !(quote_chars && (c == '\\' || c == '\''))) {
      out += static_cast<char>(c);
    } else if (n == 1 && quote_chars && (c == '\\' || c == '\'')) {
      out += '\\';
      out += static_cast<char>(c);
    } else if (n > 1) {
      // C1 controls (U+0080..U+009F) and the line and paragraph separators end lines too.
      const unsigned char d = static_cast<unsigned char>(s[i + 1]);
      const bool breaks = (n == 2 && c == 0xC2 && d < 0xA0) ||
                          (n == 3 && c == 0xE2 && d == 0x80 && (static_cast<unsigned char>(s[i + 2]) & 0xFE) == 0xA8);
      if (breaks) {
        char buf[12];
        std::snprintf(buf, sizeof buf, "\\u%04x", n == 2 ? d : 0x2000 + (static_cast<unsigned char>(s[i + 2]) - 0x80));
        out += buf;
      } else {
        out.append(s, i, n);
      }
      i += n;
      continue;
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
    ++i;
  }
  return out;
}

// A string as a one-line quoted literal.
std::string quoted(const std::string& s) { return "'" + escaped(s, true) + "'"; }

// A name from a file, with control characters escaped so that a message stays one line.
std::string printable(const std::string& s) {
  const std::string q = quoted(s);
  return q.find('\\') == std::string::npos ? s : q;
}

std::string join(const std::vector<std::string>& v, const char* sep) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : sep) + s;
  return out;
}

namespace {

// The length of the matching blocks of a[a0, a1) and b[b0, b1), longest block first.
std::size_t matched(const std::string& a, std::size_t a0, std::size_t a1, const std::string& b, std::size_t b0,
                    std::size_t b1) {
  std::size_t best = 0, ba = a0, bb = b0;
  for (std::size_t i = a0; i < a1; ++i)
    for (std::size_t j = b0; j < b1; ++j) {
      std::size_t k = 0;
      while (i + k < a1 && j + k < b1 && a[i + k] == b[j + k]) ++k;
      if (k > best) best = k, ba = i, bb = j;
    }
  if (best == 0) return 0;
  return best + matched(a, a0, ba, b, b0, bb) + matched(a, ba + best, a1, b, bb + best, b1);
}

}  // namespace

double similarity(const std::string& a, const std::string& b) {
  if (a.empty() && b.empty()) return 1.0;
  return 2.0 * static_cast<double>(matched(a, 0, a.size(), b, 0, b.size())) / static_cast<double>(a.size() + b.size());
}

// " (did you mean 'x'?)" for the closest option with similarity >= 0.5, else "".
std::string suggest(const std::string& name, const std::vector<std::string>& options) {
  double best = 0.5;
  std::string pick;
  for (const auto& o : options) {
    const double r = similarity(name, o);
    if (r > best || (r == best && !pick.empty() && o > pick) || (r == best && pick.empty())) best = r, pick = o;
  }
  return pick.empty() ? std::string() : " (did you mean '" + pick + "'?)";
}

}  // namespace vsplan::detail
