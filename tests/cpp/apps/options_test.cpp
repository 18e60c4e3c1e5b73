// Tests of the apps' one flag and config-file parser (cpp/apps/options.hpp).
#include "common/options.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/app_util.hpp"

using quadpath::apps::OptionParser;
using quadpath::apps::ParseResult;
using quadpath::apps::Range;
using quadpath::apps::UsageError;

namespace {

struct Settings {
  double rate{50.0};
  double timeout{0.2};
  int count{3};
  std::string name{"x"};
  bool fast{false};
  std::vector<double> gains;
  std::string mode{"a"};
};

void register_all(OptionParser& p, Settings& s) {
  p.add_number("rate", s.rate, {0.0, 1000.0, true, false, "Hz"});
  p.add_number("timeout", s.timeout, {0.0, 60.0, true, false, "s"});
  p.add_int("count", s.count, 1, 99);
  p.add_string("name", s.name, 8);
  p.add_flag("fast", s.fast);
  p.add_list("gains", 3, {0.0, 10.0}, [&s](const std::vector<double>& v) { s.gains = v; });
  p.add_choice("mode", {{"a", [&s] { s.mode = "a"; }}, {"b", [&s] { s.mode = "b"; }}});
}

ParseResult parse(std::vector<std::string> args, Settings& s) {
  args.insert(args.begin(), "prog");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  OptionParser p;
  register_all(p, s);
  return p.parse(static_cast<int>(argv.size()), argv.data());
}

std::string error_of(std::vector<std::string> args) {
  Settings s;
  try {
    (void)parse(std::move(args), s);
  } catch (const UsageError& e) {
    return e.what();
  }
  return "";
}

std::string write_file(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

}  // namespace

TEST(OptionParser, ValuesInBothSpellingsAndSwitches) {
  Settings s;
  ASSERT_EQ(parse({"--rate", "100", "--count=7", "--name", "abc", "--fast", "--gains", "1,2,3", "--mode=b"}, s), ParseResult::Run);
  EXPECT_DOUBLE_EQ(s.rate, 100.0);
  EXPECT_EQ(s.count, 7);
  EXPECT_EQ(s.name, "abc");
  EXPECT_TRUE(s.fast);
  EXPECT_EQ(s.gains, (std::vector<double>{1.0, 2.0, 3.0}));
  EXPECT_EQ(s.mode, "b");
  Settings t;
  t.fast = true;
  ASSERT_EQ(parse({"--fast=off"}, t), ParseResult::Run);
  EXPECT_FALSE(t.fast);
}

TEST(OptionParser, EveryNumberIsBoundedBeforeUse) {
  EXPECT_NE(error_of({"--timeout", "1e300"}).find("--timeout must be in (0, 60] s, got 1e300"), std::string::npos);
  EXPECT_NE(error_of({"--timeout", "0"}).find("(0, 60] s"), std::string::npos);   // an open end
  EXPECT_EQ(error_of({"--timeout", "60"}), "");                                   // a closed end
  EXPECT_NE(error_of({"--rate", "nan"}).find("--rate"), std::string::npos);
  EXPECT_NE(error_of({"--rate", "inf"}).find("--rate"), std::string::npos);
  EXPECT_NE(error_of({"--rate", "1e400"}).find("--rate"), std::string::npos);      // overflows a double
  EXPECT_NE(error_of({"--count", "99999999999999999999"}).find("--count"), std::string::npos);
  EXPECT_NE(error_of({"--count", "100"}).find("--count must be in [1, 99], got 100"), std::string::npos);
  EXPECT_NE(error_of({"--count", "2.5"}).find("--count"), std::string::npos);
  EXPECT_NE(error_of({"--gains", "1,2,30"}).find("--gains"), std::string::npos);
  EXPECT_NE(error_of({"--gains", "1,2"}).find("--gains"), std::string::npos);
  EXPECT_NE(error_of({"--name", "123456789"}).find("at most 8 characters"), std::string::npos);
}

TEST(OptionParser, ErrorsNameTheOptionOrTheArgument) {
  EXPECT_NE(error_of({"--bogus"}).find("--bogus"), std::string::npos);
  EXPECT_NE(error_of({"stray"}).find("stray"), std::string::npos);
  EXPECT_NE(error_of({"--rate"}).find("--rate needs a value"), std::string::npos);
  EXPECT_NE(error_of({"--mode", "c"}).find("expected one of a, b"), std::string::npos);
  EXPECT_NE(error_of({"--fast=maybe"}).find("--fast"), std::string::npos);
}

TEST(OptionParser, HelpAndVersionWinOverBadFlags) {
  Settings s;
  EXPECT_EQ(parse({"--rate", "x", "--help"}, s), ParseResult::Help);
  EXPECT_EQ(parse({"--bogus", "--version"}, s), ParseResult::Version);
}

TEST(OptionParser, ConfigFileFirstThenFlagsOnTop) {
  const std::string f = write_file("opts.conf", "# comment\nrate = 20\ncount = 5 # trailing\nfast = yes\n\nmode = b\n");
  Settings s;
  ASSERT_EQ(parse({"--rate", "30", "--config", f}, s), ParseResult::Run);
  EXPECT_DOUBLE_EQ(s.rate, 30.0);  // the flag wins wherever it stands
  EXPECT_EQ(s.count, 5);
  EXPECT_TRUE(s.fast);
  EXPECT_EQ(s.mode, "b");
}

TEST(OptionParser, ConfigErrorsNameTheFileAndLine) {
  const std::string f = write_file("bad.conf", "rate = 20\nwarp = 9\n");
  const std::string e = error_of({"--config", f});
  EXPECT_NE(e.find(f), std::string::npos);
  EXPECT_NE(e.find("line 2"), std::string::npos);
  EXPECT_NE(e.find("warp"), std::string::npos);
  EXPECT_NE(error_of({"--config", write_file("range.conf", "timeout = 1e300\n")}).find("line 1: --timeout must be in"),
            std::string::npos);
  EXPECT_NE(error_of({"--config", write_file("nested.conf", "config = other.conf\n")}).find("cannot include"),
            std::string::npos);
  EXPECT_NE(error_of({"--config", write_file("nul.conf", std::string("rate = 2\0\n", 10))}).find("NUL"), std::string::npos);
  EXPECT_NE(error_of({"--config"}).find("--config needs a value"), std::string::npos);
}

TEST(OptionParser, AnErrorQuotesAtMost200BytesOfTheBadValueNameOrLine) {
  const std::string big(1u << 20, 'q');
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"--" + big}, {big}, {"--rate", big}, {"--count", big}, {"--mode", big}, {"--gains", big + ",1,1"},
           {"--fast=" + big}}) {
    const std::string e = error_of(args);
    EXPECT_FALSE(e.empty());
    EXPECT_LT(e.size(), 400u) << e.substr(0, 400);
  }
  const std::string line = error_of({"--config", write_file("long.conf", "rate = 2\nname = " + std::string(9000, 'n') + "\n")});
  EXPECT_NE(line.find("line 2: longer than 8192 bytes"), std::string::npos) << line.substr(0, 300);
  EXPECT_LT(line.size(), 500u);
  const std::string key = error_of({"--config", write_file("key.conf", std::string(8000, 'k') + " = 1\n")});
  EXPECT_NE(key.find("unknown option 'kkk"), std::string::npos);
  EXPECT_LT(key.size(), 500u);
}

TEST(OptionParser, SpecialFilesAreRefusedAsConfigAtOnce) {
  // /dev/zero used to end in silent defaults and a FIFO used to hang: both refused before they are read.
  EXPECT_NE(error_of({"--config", "/dev/zero"}).find("character device"), std::string::npos);
  const std::string fifo = ::testing::TempDir() + "opts.fifo";
  unlink(fifo.c_str());
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(error_of({"--config", fifo}).find("FIFO"), std::string::npos);
  unlink(fifo.c_str());
  EXPECT_NE(error_of({"--config", ::testing::TempDir()}).find("directory"), std::string::npos);
  EXPECT_NE(error_of({"--config", write_file("huge.conf", std::string((1 << 20) + 1, '#'))}).find("more than the 1 MiB"),
            std::string::npos);
}

TEST(OptionParser, WithoutConfigSupportConfigIsUnknown) {
  OptionParser p(false);
  const char* argv[] = {"prog", "--config", "x"};
  EXPECT_THROW((void)p.parse(3, argv), UsageError);
}

TEST(OptionParser, NamesAreListedAndRegisteredOnce) {
  OptionParser p;
  Settings s;
  register_all(p, s);
  EXPECT_EQ(p.names(), (std::vector<std::string>{"count", "fast", "gains", "mode", "name", "rate", "timeout"}));
  EXPECT_THROW(p.add_flag("fast", s.fast), std::logic_error);
}

TEST(Range, TextAndEnds) {
  EXPECT_EQ((Range{0.0, 10000.0, true, false, "Hz"}).text(), "(0, 10000] Hz");
  EXPECT_EQ((Range{-1.5, 2.0, false, true}).text(), "[-1.5, 2)");
  EXPECT_TRUE((Range{0.0, 1.0}).contains(0.0));
  EXPECT_FALSE((Range{0.0, 1.0, true}).contains(0.0));
  EXPECT_FALSE((Range{0.0, 1.0}).contains(std::nan("")));
  EXPECT_EQ(quadpath::apps::format_number(0.2), "0.2");
  EXPECT_EQ(quadpath::apps::format_number(1e300), "1e+300");
  EXPECT_EQ(quadpath::apps::format_number(0.1 + 0.2), "0.30000000000000004");
}
