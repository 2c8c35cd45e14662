// Internal: locale-independent number parsing for the loaders in src/ (URDF, waypoint
// CSV). Not installed. std::from_chars never looks at LC_NUMERIC, so a host process that
// set a comma-decimal locale (an autopilot, a GUI) reads "8.5e-06" as 8.5e-06, not as 8.
#pragma once

#include <charconv>
#include <cmath>
#include <string_view>
#include <vector>
#include <system_error>

namespace flatrate {
namespace detail {

/// True for the blanks the loaders skip around a number: space, tab, CR, LF.
inline bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

/// `text` without leading and trailing blanks.
inline std::string_view trim_blanks(std::string_view text) {
  while (!text.empty() && is_blank(text.front())) text.remove_prefix(1);
  while (!text.empty() && is_blank(text.back())) text.remove_suffix(1);
  return text;
}

/// The fields of `line` between commas, each without its surrounding blanks ("a, b" gives
/// "a", "b"; an empty line gives one empty field).
inline std::vector<std::string_view> split_commas(std::string_view line) {
  std::vector<std::string_view> f;
  std::size_t pos = 0;
  while (true) {
    const std::size_t c = line.find(',', pos);
    f.push_back(trim_blanks(line.substr(pos, c == std::string_view::npos ? std::string_view::npos : c - pos)));
    if (c == std::string_view::npos) break;
    pos = c + 1;
  }
  return f;
}

/// Outcome of parse_finite_double.
enum class NumberParse { kOk, kNotANumber, kOutOfRange, kNotFinite };

/// Parse the whole of `text` (blanks around it allowed, one leading '+' allowed) as a
/// decimal floating-point number in the C locale, whatever the process locale is.
/// kNotANumber: empty, trailing characters, hexadecimal. kOutOfRange: beyond the double
/// range ("1e999", "1e-400"). kNotFinite: "nan", "inf" and their spellings. *out is
/// written only on kOk.
inline NumberParse parse_finite_double(std::string_view text, double* out) {
  text = trim_blanks(text);
  if (!text.empty() && text.front() == '+') {
    text.remove_prefix(1);
    if (!text.empty() && (text.front() == '+' || text.front() == '-')) return NumberParse::kNotANumber;
  }
  if (text.empty()) return NumberParse::kNotANumber;
  double v = 0;
  const char* end = text.data() + text.size();
  const std::from_chars_result r = std::from_chars(text.data(), end, v, std::chars_format::general);
  if (r.ptr != end) return NumberParse::kNotANumber;
  if (r.ec == std::errc::result_out_of_range) return NumberParse::kOutOfRange;
  if (r.ec != std::errc()) return NumberParse::kNotANumber;
  if (!std::isfinite(v)) return NumberParse::kNotFinite;
  *out = v;
  return NumberParse::kOk;
}

}  // namespace detail
}  // namespace flatrate

namespace flatrate {
namespace detail {

/// A short phrase for a failed NumberParse, for messages ("is not a number").
inline const char* number_parse_problem(NumberParse p) {
  switch (p) {
    case NumberParse::kOk: return "is a number";
    case NumberParse::kNotANumber: return "is not a number";
    case NumberParse::kOutOfRange: return "is out of the range of a double";
    case NumberParse::kNotFinite: return "is not a finite number";
  }
  return "is not a number";
}

}  // namespace detail
}  // namespace flatrate
