// core/strings.h: edit distance, "did you mean" suggestions, comma lists, shell quoting.
#include "core/strings.h"

#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace pbac::core {
namespace {

TEST(EditDistance, KnownValues) {
  EXPECT_EQ(EditDistance("kitten", "sitting"), 3);
  EXPECT_EQ(EditDistance("sitting", "kitten"), 3);
  EXPECT_EQ(EditDistance("saturday", "sunday"), 3);
  EXPECT_EQ(EditDistance("flaw", "lawn"), 2);
  EXPECT_EQ(EditDistance("hoper", "hopper"), 1);     // one insertion
  EXPECT_EQ(EditDistance("hopper", "hoper"), 1);     // one deletion
  EXPECT_EQ(EditDistance("walker", "walkes"), 1);    // one substitution
  EXPECT_EQ(EditDistance("ab", "ba"), 2);            // no transpositions in Levenshtein
  EXPECT_EQ(EditDistance("abc", "xyz"), 3);
}

TEST(EditDistance, EmptyAndIdentical) {
  EXPECT_EQ(EditDistance("", ""), 0);
  EXPECT_EQ(EditDistance("", "abc"), 3);
  EXPECT_EQ(EditDistance("abcd", ""), 4);
  EXPECT_EQ(EditDistance("hopper-hop", "hopper-hop"), 0);
  EXPECT_EQ(EditDistance("a", "a"), 0);
}

TEST(ClosestMatch, SuggestsNearestCandidate) {
  const std::vector<std::string> tasks = {"cartpole-swingup", "hopper", "walker", "cheetah"};
  EXPECT_EQ(ClosestMatch("hoper", tasks), "hopper");
  EXPECT_EQ(ClosestMatch("walkre", tasks), "walker");
  EXPECT_EQ(ClosestMatch("cartpole-swingip", tasks), "cartpole-swingup");
  EXPECT_EQ(ClosestMatch("hopper", tasks), "hopper");
}

TEST(ClosestMatch, NothingCloseGivesEmpty) {
  const std::vector<std::string> tasks = {"cartpole-swingup", "hopper", "walker"};
  EXPECT_EQ(ClosestMatch("zzzzzzzzz", tasks), "");
  EXPECT_EQ(ClosestMatch("hoper", {}), "");
}

TEST(ClosestMatch, LimitIsMaxOfTwoAndAThirdOfTheWord) {
  // |word| = 6: limit 2.
  EXPECT_EQ(ClosestMatch("abcdef", {"abcdxx"}), "abcdxx");
  EXPECT_EQ(ClosestMatch("abcdef", {"abcxxx"}), "");
  // |word| = 12: limit 4.
  EXPECT_EQ(ClosestMatch("abcdefghijkl", {"abcdefghxxxx"}), "abcdefghxxxx");
  EXPECT_EQ(ClosestMatch("abcdefghijkl", {"abcdefgxxxxx"}), "");
  // Short words still get distance 2.
  EXPECT_EQ(ClosestMatch("ab", {"xy"}), "xy");
  EXPECT_EQ(ClosestMatch("ab", {"xyz"}), "");
}

TEST(ClosestMatch, PrefersSmallestDistanceThenFirst) {
  EXPECT_EQ(ClosestMatch("hopper", {"hoppxx", "hoppex"}), "hoppex");
  EXPECT_EQ(ClosestMatch("hopper", {"hoppea", "hoppeb"}), "hoppea");
}

TEST(JoinComma, Joins) {
  EXPECT_EQ(JoinComma({}), "");
  EXPECT_EQ(JoinComma({"a"}), "a");
  EXPECT_EQ(JoinComma({"a", "b", "c"}), "a, b, c");
  EXPECT_EQ(JoinComma({"cartpole-swingup", "hopper-hop"}), "cartpole-swingup, hopper-hop");
}

TEST(JoinComma, KeepsEmptyItems) {
  // One separator between every two items, whatever they contain.
  EXPECT_EQ(JoinComma({"a", ""}), "a, ");
  EXPECT_EQ(JoinComma({"", "b"}), ", b");
  EXPECT_EQ(JoinComma({"", ""}), ", ");
  EXPECT_EQ(JoinComma({"a", "", "c"}), "a, , c");
}

}  // namespace
}  // namespace pbac::core

namespace pbac::core {
namespace {

TEST(ShellQuote, PlainWordsStayAndTheShellReadsEveryOtherBack) {
  EXPECT_EQ(ShellQuote("--training.max_steps=1000"), "--training.max_steps=1000");
  EXPECT_EQ(ShellQuote("a b"), "'a b'");
  EXPECT_EQ(ShellQuote(""), "''");
  EXPECT_EQ(ShellQuote("it's"), "'it'\\''s'");
  // A real shell reads each quoted word back as it was.
  for (const std::string word : {"a b", "it's", "$HOME", "x;rm -rf /tmp/nothing", "\"q\"", "*", "tab\there", "é"}) {
    const std::string command = "bash -c 'printf %s \"$0\"' " + ShellQuote(word);
    std::FILE* pipe = ::popen(command.c_str(), "r");
    ASSERT_NE(pipe, nullptr);
    std::string out;
    char buffer[256];
    while (const size_t n = std::fread(buffer, 1, sizeof(buffer), pipe)) out.append(buffer, n);
    EXPECT_EQ(::pclose(pipe), 0) << command;
    EXPECT_EQ(out, word) << command;
  }
}

}  // namespace
}  // namespace pbac::core
