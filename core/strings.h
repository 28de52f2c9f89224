// Small string helpers for error messages and command lines.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace pbac::core {

// Levenshtein distance (insert, delete, substitute, each cost 1).
int EditDistance(std::string_view a, std::string_view b);
// The candidate closest to `word` by edit distance, or "" if none is within max(2, |word|/3).
std::string ClosestMatch(std::string_view word, const std::vector<std::string>& candidates);
// "a, b, c"
std::string JoinComma(const std::vector<std::string>& items);
// "a,b,c" -> {"a", "b", "c"}. An empty item ("a,,b", "a,", "") or an item listed twice is
// refused: core::Error(kUsage) naming `what` (the flag or key) and the text.
std::vector<std::string> SplitCommaList(std::string_view text, std::string_view what);
// `word` as a POSIX shell reads it back: as it is when it holds only characters the shell never
// treats specially (letters, digits, -_./=:,+@%), else single-quoted ('it'\''s').
std::string ShellQuote(std::string_view word);

}  // namespace pbac::core
