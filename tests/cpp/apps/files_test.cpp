// Tests of the apps' handling of a user's files (cpp/apps/files.hpp).
#include "common/files.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fstream>
#include <sstream>
#include <string>

#include "common/app_util.hpp"

using quadpath::apps::check_output_path;
using quadpath::apps::read_user_file;
using quadpath::apps::UsageError;
using quadpath::apps::write_output_file;

namespace {

std::string temp(const std::string& name) {
  const std::string p = ::testing::TempDir() + name;
  unlink(p.c_str());
  return p;
}

std::string write_file(const std::string& name, const std::string& text) {
  const std::string path = temp(name);
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string read_error(const std::string& path, std::size_t max = 1 << 20) {
  try {
    (void)read_user_file(path, max, "config file");
  } catch (const UsageError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(ReadUserFile, ReadsARegularFileWhole) {
  const std::string text = std::string("a = 1\n") + std::string(10000, 'x') + "\n";
  EXPECT_EQ(read_user_file(write_file("whole.txt", text), 1 << 20, "config file"), text);
  EXPECT_EQ(read_user_file(write_file("empty.txt", ""), 1 << 20, "config file"), "");
}

TEST(ReadUserFile, ErrorsNameTheFileAndTheReason) {
  const std::string e = read_error("/nonexistent/x.conf");
  EXPECT_NE(e.find("cannot read config file '/nonexistent/x.conf'"), std::string::npos);
  EXPECT_NE(e.find("No such file"), std::string::npos);
}

TEST(ReadUserFile, SpecialFilesAreRefusedWithoutBlocking) {
  EXPECT_NE(read_error("/dev/zero").find("it is a character device, not a regular file"), std::string::npos);
  EXPECT_NE(read_error("/dev/null").find("character device"), std::string::npos);
  EXPECT_NE(read_error(::testing::TempDir()).find("directory"), std::string::npos);
  const std::string fifo = temp("files.fifo");
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);  // no writer: opening it for reading would block forever
  EXPECT_NE(read_error(fifo).find("FIFO"), std::string::npos);
  unlink(fifo.c_str());
}

TEST(ReadUserFile, SizeIsBounded) {
  const std::string f = write_file("big.txt", std::string(5000, 'x'));
  EXPECT_NE(read_error(f, 4096).find("it is 4 KiB, more than the 4 KiB allowed"), std::string::npos);
  EXPECT_EQ(read_error(f, 5000), "");
}

TEST(WriteOutputFile, CreatesAndReplacesARegularFile) {
  const std::string f = temp("out.json");
  EXPECT_EQ(write_output_file(f, "{\"a\": 1}\n"), "");
  EXPECT_EQ(slurp(f), "{\"a\": 1}\n");
  EXPECT_EQ(write_output_file(f, "{}\n"), "");
  EXPECT_EQ(slurp(f), "{}\n");  // replaced, not appended, no tail left
}

TEST(WriteOutputFile, NeverWritesThroughASymlinkOrIntoAFifo) {
  const std::string target = write_file("precious.txt", "the user's data\n");
  const std::string link = temp("link.json");
  ASSERT_EQ(symlink(target.c_str(), link.c_str()), 0);
  EXPECT_NE(write_output_file(link, "overwritten\n"), "");
  EXPECT_EQ(slurp(target), "the user's data\n");
  const std::string fifo = temp("out.fifo");
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(write_output_file(fifo, "x"), "");  // no reader: refused at once, never waits
  unlink(fifo.c_str());
  unlink(link.c_str());
}

TEST(CheckOutputPath, RefusesWhatCouldNotBeWrittenSafely) {
  auto error = [](const std::string& p) {
    try {
      check_output_path(p, "--stats-json");
    } catch (const UsageError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error(temp("new.json")), "");
  EXPECT_EQ(error(write_file("old.json", "{}")), "");
  EXPECT_NE(error("/nonexistent/dir/s.json").find("--stats-json '/nonexistent/dir/s.json'"), std::string::npos);
  EXPECT_NE(error("/dev/null").find("character device"), std::string::npos);
  EXPECT_NE(error(::testing::TempDir()).find("directory"), std::string::npos);
  const std::string link = temp("dangling.json");
  ASSERT_EQ(symlink("/nonexistent/target", link.c_str()), 0);
  EXPECT_NE(error(link).find("symbolic link"), std::string::npos);
  unlink(link.c_str());
  EXPECT_NE(error("").find("empty"), std::string::npos);
}
