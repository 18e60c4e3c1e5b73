// Tests of the --stats-json writer (cpp/apps/json_writer.hpp) and the histogram summary (loop_stats.hpp).
#include "common/json_writer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "common/loop_stats.hpp"

using quadpath::apps::JsonWriter;

TEST(JsonWriter, WritesNestedObjectsInOrder) {
  JsonWriter js;
  js.field("a", int64_t{1}).begin("b").field("c", 0.5).field("d", true).end().field("e", "x");
  EXPECT_EQ(js.str(), "{\n  \"a\": 1,\n  \"b\": {\n    \"c\": 0.5,\n    \"d\": true\n  },\n  \"e\": \"x\"\n}\n");
}

TEST(JsonWriter, NonFiniteNumbersAreNullAndStringsEscaped) {
  JsonWriter js;
  js.field("nan", std::nan("")).field("inf", std::numeric_limits<double>::infinity()).field("s", "a\"b\\c\nd\x01");
  EXPECT_EQ(js.str(), "{\n  \"nan\": null,\n  \"inf\": null,\n  \"s\": \"a\\\"b\\\\c\\nd\\u0001\"\n}\n");
}

TEST(JsonWriter, EmptyAndUnclosedObjects) {
  EXPECT_EQ(JsonWriter().str(), "{}\n");
  JsonWriter js;
  js.begin("open").field("k", int64_t{-3});
  EXPECT_EQ(js.str(), "{\n  \"open\": {\n    \"k\": -3\n  }\n}\n");
  JsonWriter e;
  e.begin("empty").end();
  EXPECT_EQ(e.str(), "{\n  \"empty\": {}\n}\n");
}

TEST(JsonWriter, HistogramSummaryHasEveryFigure) {
  quadpath::apps::DurationHistogram h;
  for (int i = 1; i <= 100; ++i) h.add(i);
  JsonWriter js;
  quadpath::apps::write_summary(js, "jitter_us", h);
  const std::string s = js.str();
  for (const char* key : {"\"p50\": 50.1", "\"p99\": 99.1", "\"max\": 100", "\"mean\": 50.5", "\"count\": 100"}) {
    EXPECT_NE(s.find(key), std::string::npos) << key << " in " << s;
  }
}
