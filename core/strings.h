// Small string helpers for error messages.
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

}  // namespace pbac::core
