#include "common/result.h"

#include <memory>

#include <gtest/gtest.h>

namespace swimcap {
namespace {

Result<int> Half(int x) {
  if (x % 2 != 0) return MakeError(ErrorCode::kInvalidArgument, "{} is odd", x);
  return x / 2;
}

Result<int> Quarter(int x) {
  SWIMCAP_ASSIGN_OR_RETURN(int h, Half(x));
  SWIMCAP_ASSIGN_OR_RETURN(int q, Half(h));
  return q;
}

Status CheckPositive(int x) {
  if (x <= 0) return MakeError(ErrorCode::kInvalidArgument, "{} is not positive", x);
  return OkStatus();
}

Status CheckAll(int x) {
  SWIMCAP_RETURN_IF_ERROR(CheckPositive(x));
  SWIMCAP_RETURN_IF_ERROR(Half(x));
  return OkStatus();
}

TEST(ResultTest, ValueAndError) {
  auto ok = Half(8);
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(*ok, 4);
  auto bad = Half(3);
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(bad.error().ToString(), "invalid-argument: 3 is odd");
  EXPECT_EQ(bad.ValueOr(-1), -1);
}

TEST(ResultTest, PropagatesThroughMacros) {
  EXPECT_EQ(*Quarter(8), 2);
  EXPECT_EQ(Quarter(6).error().message, "3 is odd");
  EXPECT_TRUE(CheckAll(4).ok());
  EXPECT_EQ(CheckAll(-2).error().message, "-2 is not positive");
  EXPECT_EQ(CheckAll(5).error().message, "5 is odd");
}

TEST(ResultTest, MoveOnlyValues) {
  Result<std::unique_ptr<int>> r(std::make_unique<int>(7));
  std::unique_ptr<int> p = std::move(r).value();
  EXPECT_EQ(*p, 7);
}

TEST(ResultTest, ContextAndThrow) {
  Error e = MakeError(ErrorCode::kIo, "disk gone");
  EXPECT_EQ(e.Context("writing cam1.mkv").message, "writing cam1.mkv: disk gone");
  Result<int> r = e;
  EXPECT_THROW(std::move(r).ValueOrThrow(), ErrorException);
}

}  // namespace
}  // namespace swimcap
