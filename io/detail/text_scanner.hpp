#pragma once
// A fast line-aware tokenizer over a byte range for the text formats (PLY ASCII, OBJ, OFF,
// STL ASCII): no copies, no locale, fast_float for reals and std::from_chars for integers, and
// a 1-based line counter so every error can say where it happened.

#include "engine/types.hpp"

#include <fast_float/fast_float.h>

#include <charconv>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

namespace psm::io::detail {

/// Up to 24 characters of `s`, quoted, non-printable bytes as \xNN (corrupt input can hold
/// anything, and messages must stay one readable line).
inline std::string quote(std::string_view s) {
  static const char* hex = "0123456789abcdef";
  std::string out = "'";
  const std::size_t n = s.size() < 24 ? s.size() : 24;
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c >= 0x20 && c < 0x7f && c != '\'') {
      out += char(c);
    } else {
      out += "\\x";
      out += hex[c >> 4];
      out += hex[c & 15];
    }
  }
  if (s.size() > n) out += "...";
  return out + "'";
}

/// Blanks separate tokens within a line; '\n' ends a line ("\r\n" works since '\r' is blank).
inline bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }
inline bool is_space(char c) { return is_blank(c) || c == '\n'; }

class TextScanner {
public:
  TextScanner(const char* begin, const char* end, const std::string& name, std::size_t line = 1)
      : begin_(begin), p_(begin), end_(end), name_(name), line_(line) {}

  const char* pos() const { return p_; }
  const char* end() const { return end_; }
  std::size_t line() const { return line_; }
  const std::string& name() const { return name_; }
  bool at_end() const { return p_ == end_; }
  std::size_t remaining() const { return std::size_t(end_ - p_); }

  void skip_blanks() {
    while (p_ != end_ && is_blank(*p_)) ++p_;
    if (continuation_ && p_ != end_ && *p_ == '\\') [[unlikely]]
      skip_continuations();
  }
  /// Skips blanks; true at '\n' or the end of the input.
  bool at_eol() {
    skip_blanks();
    return p_ == end_ || *p_ == '\n';
  }
  /// Moves to the start of the next line (or the end of the input).
  void next_line() {
    if (p_ != end_ && *p_ == '\n' && !(continuation_ && continued(p_))) {  // the usual case
      ++p_;
      ++line_;
      return;
    }
    for (;;) {
      const void* found = std::memchr(p_, '\n', std::size_t(end_ - p_));
      if (!found) {
        p_ = end_;
        return;
      }
      const char* nl = static_cast<const char*>(found);
      p_ = nl + 1;
      ++line_;
      if (!continuation_ || !continued(nl)) return;
    }
  }
  /// Skips blank lines and, when comment != 0, lines whose first token starts with it.
  /// Leaves the scanner on the first token of the next content line; false at end of input.
  bool skip_empty_lines(char comment = 0) {
    for (;;) {
      skip_blanks();
      if (p_ == end_) return false;
      if (*p_ == '\n') {
        ++p_;
        ++line_;
      } else if (comment && *p_ == comment) {
        next_line();  // a comment does not continue (continued()): "# C:\models\" ends there
      } else {
        return true;
      }
    }
  }
  /// Skips whitespace including newlines (token streams such as ASCII STL); false at the end.
  bool skip_space() {
    for (;;) {
      skip_blanks();
      if (p_ == end_) return false;
      if (*p_ != '\n') return true;
      ++p_;
      ++line_;
    }
  }
  /// The rest of this line without its leading and trailing blanks (a CR included); the cursor
  /// moves to its end.
  std::string_view rest_of_line() {
    skip_blanks();
    const char* b = p_;
    const char* e = b;
    while (e != end_ && *e != '\n') ++e;
    const char* t = e;
    while (t != b && is_space(t[-1])) --t;
    p_ = e;
    return {b, std::size_t(t - b)};
  }
  /// rest_of_line() of a statement that goes on (set_continuation) over the lines after a '\'
  /// ending its line, as next_line() skips them: the pieces without their backslashes, joined by
  /// one blank ("g a\" then "b" is "a b"); the cursor moves to the end of its last line.
  std::string rest_of_statement() {
    std::string out(rest_of_line());
    // At a line's '\n' that continued() says goes on, or at the end after a last backslash.
    while (continuation_ && !out.empty() && out.back() == '\\' &&
           (p_ == end_ || continued(p_))) {
      out.pop_back();
      while (!out.empty() && is_space(out.back())) out.pop_back();
      if (p_ == end_) break;
      ++p_, ++line_;
      const std::string_view more = rest_of_line();
      if (!more.empty()) out += (out.empty() ? "" : " ") + std::string(more);
    }
    // A backslash still ending it ("a\\" over an empty line) would continue the line it is
    // written on and swallow the next: dropped, unless a comment holds it (comments do not
    // continue, see continued()).
    if (continuation_ && (comment_ == 0 || out.find(comment_) == std::string::npos))
      while (!out.empty() && (out.back() == '\\' || is_space(out.back()))) out.pop_back();
    return out;
  }
  /// The next token on this line (empty at the end of the line).
  std::string_view word() {
    skip_blanks();
    const char* b = p_;
    while (p_ != end_ && !is_space(*p_)) ++p_;
    return {b, std::size_t(p_ - b)};
  }
  /// The token at the cursor without consuming it (for messages).
  std::string_view peek_word() const {
    const char* e = p_;
    while (e != end_ && !is_space(*e)) ++e;
    return {p_, std::size_t(e - p_)};
  }

  /// Reads a real from the current line: false at the end of the line; throws on a token that
  /// is not a number. T is float or double (parsed directly, so floats round-trip exactly).
  template <class T>
  bool read_real(T& v) {
    if (at_eol()) return false;
    const char* e = parse_real(p_, v);
    if (!e) fail("expected a number, found " + quote(peek_word()));
    p_ = e;
    return true;
  }
  /// Parses a real at b (a leading '+' allowed) that ends where token_ends(): the end of it, or
  /// null when there is none. Out of range still parses (to +-inf or 0): the callers' finiteness
  /// checks report it.
  template <class T>
  const char* parse_real(const char* b, T& v) const {
    if (b != end_ && *b == '+' && b + 1 != end_ && *(b + 1) != '-') ++b;  // fast_float: no '+'
    const auto r = fast_float::from_chars(b, end_, v);
    const bool parsed = r.ec == std::errc() || r.ec == std::errc::result_out_of_range;
    return parsed && r.ptr != b && token_ends(r.ptr) ? r.ptr : nullptr;
  }
  /// Reads an integer from the current line: false at the end of the line; throws otherwise.
  bool read_int(std::int64_t& v) {
    if (at_eol()) return false;
    const char* e = parse_int(p_, v);
    if (!e || !token_ends(e)) fail("expected an integer, found " + quote(peek_word()));
    p_ = e;
    return true;
  }
  /// Parses an integer at b (optional sign); the end of it, or null when there is none.
  const char* parse_int(const char* b, std::int64_t& v) const {
    if (b != end_ && *b == '+' && b + 1 != end_ && *(b + 1) != '-') ++b;
    const auto r = std::from_chars(b, end_, v);
    return r.ec == std::errc() ? r.ptr : nullptr;
  }
  void set_pos(const char* p) { p_ = p; }
  /// A format whose comments start with c ('#': OBJ, OFF): a number may end at one glued to it
  /// ("0 0 1#c", as a comment ends a face line).
  void set_comment(char c) { comment_ = c; }
  /// A format whose statements continue on the next line after a '\' that ends a line (OBJ:
  /// long face lines): the backslash and the line break read as a blank. Comment lines do not
  /// continue. Error messages name the physical line.
  void set_continuation(bool on) { continuation_ = on; }
  /// Whether a number ends at p: the input's end, a blank or newline, the comment character, or
  /// a line continuation ("3\" at the end of a line).
  bool token_ends(const char* p) const {
    return p == end_ || is_space(*p) || (comment_ != 0 && *p == comment_) ||
           (continuation_ && *p == '\\' && continuation_end(p));
  }

  /// "name: line N: what".
  [[noreturn]] void fail(const std::string& what) const {
    throw IoError(name_ + ": line " + std::to_string(line_) + ": " + what);
  }

private:
  // Past line continuations at the cursor and the blanks after each (out of skip_blanks' inlined
  // path, which every token takes).
  [[gnu::noinline]] void skip_continuations() {
    while (p_ != end_ && *p_ == '\\') {
      const char* e = continuation_end(p_);
      if (!e) return;
      if (e[-1] == '\n') ++line_;
      p_ = e;
      while (p_ != end_ && is_blank(*p_)) ++p_;
    }
  }
  // Past the "\ blanks \n" at p (the end of the input when the backslash ends it), or null
  // when the backslash at p is not the last non-blank of its line.
  const char* continuation_end(const char* p) const {
    ++p;
    while (p != end_ && is_blank(*p)) ++p;
    if (p == end_) return p;
    return *p == '\n' ? p + 1 : nullptr;
  }
  // Whether the line that ends at the '\n' at nl ends in a continuation: its last non-blank is a
  // backslash that no comment on the line holds ("f 1 2 3 # a\" ends the face, and a comment
  // line such as "# C:\models\" ends where it ends).
  bool continued(const char* nl) const {
    const char* b = nl;
    while (b != begin_ && is_blank(b[-1])) --b;
    if (b == begin_ || b[-1] != '\\') return false;
    if (comment_ == 0) return true;
    for (const char* q = b - 1; q != begin_ && q[-1] != '\n'; --q)
      if (q[-1] == comment_) return false;
    return true;
  }

  const char* begin_;
  const char* p_;
  const char* end_;
  const std::string& name_;
  std::size_t line_;
  char comment_ = 0;
  bool continuation_ = false;
};

}  // namespace psm::io::detail
