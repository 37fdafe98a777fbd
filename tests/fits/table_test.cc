#include "fits/table.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "tests/fits/temp_dir.h"

namespace fits {
namespace {

using ::testing::HasSubstr;

constexpr const char* kF =
    "d,N,L,p_tilde,mu,F,F_se,n_runs,n_states\n"
    "2,64,8,0.05,0.05,0.9,0.01,100,1000\n"
    "2,64,8,0.05,0.06,0.5,0.02,100,1000\n"
    "2,32,5.656854249492381,0.05,0.05,0.8,0.02,100,1000\n"
    "2,32,5.656854249492381,0.05,0.07,nan,nan,0,0\n"
    "3,64,4,0.05,0.05,0.7,0.02,100,1000\n";

TEST(TableTest, ParsesRowsWithNaNAndComputesNothingElse) {
  const Table t = parse_table_csv(kF, Observable::kF, "F.csv");
  ASSERT_EQ(t.rows.size(), 5u);
  EXPECT_EQ(t.rows[0].d, 2);
  EXPECT_EQ(t.rows[0].N, 64);
  EXPECT_DOUBLE_EQ(t.rows[0].L, 8.0);
  EXPECT_DOUBLE_EQ(t.rows[0].value, 0.9);
  EXPECT_DOUBLE_EQ(t.rows[0].se, 0.01);
  EXPECT_EQ(t.rows[0].n_meas, 1000);
  EXPECT_TRUE(std::isnan(t.rows[3].value));
  EXPECT_EQ(t.hash.size(), 16u);
}

TEST(TableTest, ColumnsAreFoundByNameInAnyOrderWithExtras) {
  const Table t = parse_table_csv(
      "mu,mean,extra,se,n_meas,n_runs,p_tilde,N,d,n_censored\n0.05,0.01,x,0.001,30,10,0.05,64,2,"
      "3\n",
      Observable::kGammaMs, "gamma_ms.csv");
  ASSERT_EQ(t.rows.size(), 1u);
  EXPECT_DOUBLE_EQ(t.rows[0].mu, 0.05);
  EXPECT_DOUBLE_EQ(t.rows[0].L, 8.0);  // no L column: N^(1/d)
  EXPECT_EQ(t.rows[0].n_censored, 3);
}

TEST(TableTest, ErrorsNameFileLineAndColumn) {
  try {
    parse_table_csv("d,N,L,p_tilde,mu,F,n_runs,n_states\n", Observable::kF, "F.csv");
    FAIL() << "missing F_se accepted";
  } catch (const TableError& e) {
    EXPECT_THAT(e.what(), HasSubstr("F.csv:1"));
    EXPECT_THAT(e.what(), HasSubstr("F_se"));
  }
  try {
    parse_table_csv("d,N,L,p_tilde,mu,mean,se,n_runs,n_meas\n2,64,8,0.05,zero,1,1,10,10\n",
                    Observable::kGammaSlip, "gamma_slip.csv");
    FAIL() << "non-number accepted";
  } catch (const TableError& e) {
    EXPECT_THAT(e.what(), HasSubstr("gamma_slip.csv:2"));
    EXPECT_THAT(e.what(), HasSubstr("'mu'"));
  }
  EXPECT_THROW(
      parse_table_csv("d,N,L,p_tilde,mu,F,F_se,n_runs,n_states\n2,64,9,0.05,0.05,1,0,1,1\n",
                      Observable::kF, "F.csv"),
      TableError);  // L is not N^(1/d)
  EXPECT_THROW(parse_table_csv("d,N,L,p_tilde,mu,F,F_se,n_runs,n_states\n2,64,8,0.05\n",
                               Observable::kF, "F.csv"),
               TableError);  // short row
  EXPECT_THROW(parse_table_csv("", Observable::kF, "F.csv"), TableError);
}

TEST(TableTest, GroupsByDimensionAndPressureAndSortsBySizeAndMu) {
  TableSet set;
  set.tables[0] = parse_table_csv(kF, Observable::kF, "F.csv");
  const std::vector<Group> groups = group_tables(set);
  ASSERT_EQ(groups.size(), 2u);
  EXPECT_EQ(groups[0].key.d, 2);
  EXPECT_EQ(groups[1].key.d, 3);
  const auto& rows = groups[0].rows[0];
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0].N, 32);  // different mu grids per N are kept as they are
  EXPECT_DOUBLE_EQ(rows[1].mu, 0.07);
  EXPECT_EQ(rows[2].N, 64);
  EXPECT_EQ(groups[0].sizes(), (std::vector<std::int64_t>{32, 64}));
  EXPECT_TRUE(groups[0].present[0]);
  EXPECT_FALSE(groups[0].present[1]);
}

TEST(TableTest, DuplicateRowsAreRefused) {
  TableSet set;
  set.tables[0] = parse_table_csv(
      "d,N,L,p_tilde,mu,F,F_se,n_runs,n_states\n2,64,8,0.05,0.05,1,0,10,10\n"
      "2,64,8,0.05,0.05,1,0,10,10\n",
      Observable::kF, "F.csv");
  EXPECT_THROW(group_tables(set), TableError);
}

TEST(TableTest, WriteThenReadRoundTripsEveryNumber) {
  testing::TempDir dir;
  Table t;
  t.observable = Observable::kGammaMs;
  TableRow row;
  row.d = 2;
  row.N = 128;
  row.L = std::sqrt(128.0);
  row.p_tilde = 0.001;
  row.mu = 0.061;
  row.value = 0.1234567890123;
  row.se = std::nan("");
  row.n_runs = 400;
  row.n_meas = 399;
  row.n_censored = 1;
  t.rows.push_back(row);
  write_table_csv(dir.path() / "gamma_ms.csv", t);
  const TableSet set = read_table_dir(dir.path());
  ASSERT_TRUE(set.tables[2].has_value());
  EXPECT_FALSE(set.tables[0].has_value());
  const TableRow& back = set.tables[2]->rows.at(0);
  EXPECT_EQ(back.value, row.value);
  EXPECT_EQ(back.mu, row.mu);
  EXPECT_TRUE(std::isnan(back.se));
  EXPECT_EQ(back.n_censored, 1);
}

TEST(TableTest, DirectoryWithoutTablesIsBadInput) {
  testing::TempDir dir;
  EXPECT_THROW(read_table_dir(dir.path()), TableError);
  EXPECT_THROW(read_table_dir(dir.path() / "missing"), TableError);
}

}  // namespace
}  // namespace fits
