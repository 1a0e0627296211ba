// The particle-field registry (pd/fields.h): declarations drive resize, permute, the records of a
// role and the layout string; each operation is checked against the same operation done by hand.
#include <shard/pd/fields.h>

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <stdexcept>
#include <vector>

using shard::pd::FieldRole;
using shard::pd::HaloGroup;
using shard::pd::ParticleFields;

namespace
{
  struct Arrays
  {
    std::vector<double>                u3;   // interleaved, 3 per particle
    std::array<std::vector<double>, 3> v;    // one array per component
    std::vector<std::uint8_t>          flag; // 1 per particle
    std::vector<int>                   body; // reference
    std::vector<double>                work; // scratch
    ParticleFields                     fields;
    Arrays()
    {
      fields.add("u", u3, 3, FieldRole::state);
      fields.add("v", v, FieldRole::state, -1.0);
      fields.add("flag", flag, 1, FieldRole::state, 1.0);
      fields.add("body", body, 1, FieldRole::reference, 7.0);
      fields.add("work", work, 1, FieldRole::scratch);
    }
    void
    fill()
    {
      for (std::size_t i = 0; i < body.size(); ++i)
        {
          for (int c = 0; c < 3; ++c)
            {
              u3[3 * i + c] = 10.0 * i + c;
              v[c][i]       = -100.0 * i - c;
            }
          flag[i] = static_cast<std::uint8_t>(i % 2);
          body[i] = static_cast<int>(i);
        }
    }
  };
} // namespace

TEST(ParticleFields, ResizeGivesEveryFieldItsInitialValueAndKeepsOldValues)
{
  Arrays a;
  a.fields.resize(4);
  ASSERT_EQ(a.u3.size(), 12u);
  ASSERT_EQ(a.v[2].size(), 4u);
  EXPECT_EQ(a.v[1][3], -1.0);
  EXPECT_EQ(a.flag[0], 1);
  EXPECT_EQ(a.body[2], 7);
  a.fill();
  a.fields.resize(6);
  EXPECT_EQ(a.u3[3 * 3 + 2], 32.0); // kept
  EXPECT_EQ(a.u3[3 * 5], 0.0);      // new
  EXPECT_EQ(a.v[0][5], -1.0);
  EXPECT_EQ(a.body[5], 7);
  a.fields.resize(2);
  EXPECT_EQ(a.work.size(), 2u);
  EXPECT_EQ(a.u3.size(), 6u);
}

TEST(ParticleFields, PermuteReordersEveryField)
{
  Arrays a;
  a.fields.resize(4);
  a.fill();
  const std::vector<std::size_t> order{2, 0, 3, 1};
  a.fields.permute(order);
  for (std::size_t k = 0; k < 4; ++k)
    {
      const auto i = order[k];
      EXPECT_EQ(a.body[k], static_cast<int>(i));
      EXPECT_EQ(a.u3[3 * k + 1], 10.0 * i + 1);
      EXPECT_EQ(a.v[2][k], -100.0 * i - 2);
      EXPECT_EQ(a.flag[k], i % 2);
    }
}

TEST(ParticleFields, RecordsOfARoleRoundTrip)
{
  Arrays a;
  a.fields.resize(3);
  a.fill();
  // state: u (3 doubles), v (3 doubles), flag (1 byte)
  EXPECT_EQ(a.fields.record_bytes(FieldRole::state), 6 * sizeof(double) + 1);
  EXPECT_EQ(a.fields.record_bytes(FieldRole::reference), sizeof(int));
  EXPECT_EQ(a.fields.layout(FieldRole::state), "u:3:8,v:3:8,flag:1:1");
  std::vector<char> record;
  a.fields.pack(FieldRole::state, 1, record);
  ASSERT_EQ(record.size(), a.fields.record_bytes(FieldRole::state));

  Arrays b;
  b.fields.resize(3);
  const char *end = b.fields.unpack(FieldRole::state, 2, record.data());
  EXPECT_EQ(end, record.data() + record.size());
  for (int c = 0; c < 3; ++c)
    {
      EXPECT_EQ(b.u3[3 * 2 + c], a.u3[3 * 1 + c]);
      EXPECT_EQ(b.v[c][2], a.v[c][1]);
    }
  EXPECT_EQ(b.flag[2], a.flag[1]);
  EXPECT_EQ(b.body[2], 7); // not of the state role: untouched
  EXPECT_EQ(b.u3[0], 0.0); // other particles untouched
}

TEST(ParticleFields, MemoryCountsEveryComponent)
{
  Arrays a;
  EXPECT_EQ(a.fields.bytes_per_particle(), 6 * sizeof(double) + 1 + sizeof(int) + sizeof(double));
  EXPECT_EQ(a.fields.n_fields(), 5u);
  EXPECT_TRUE(a.fields.has("flag"));
  EXPECT_FALSE(a.fields.has("psi"));
}

TEST(ParticleFields, ARepeatedNameOrNoComponentIsRefused)
{
  Arrays              a;
  std::vector<double> other;
  EXPECT_THROW(a.fields.add("u", other, 1, FieldRole::state), std::logic_error);
  EXPECT_THROW(a.fields.add("w", other, 0, FieldRole::state), std::logic_error);
}

TEST(ParticleFields, HaloGroupsViewTheirArrays)
{
  // A group lists the arrays of its fields in declaration order: an interleaved field as one
  // view of stride 3, a per-component one as three views of stride 1, a byte field as bytes; a
  // field of another type or an unknown name cannot be carried.
  Arrays a;
  a.fields.resize(4);
  a.fields.carry("flag", HaloGroup::motion);
  a.fields.carry("u", HaloGroup::motion);
  a.fields.carry("v", HaloGroup::bonds);
  const auto motion = a.fields.group(HaloGroup::motion);
  ASSERT_EQ(motion.size(), 2u);
  EXPECT_EQ(motion[0].values, a.u3.data());
  EXPECT_EQ(motion[0].bytes, nullptr);
  EXPECT_EQ(motion[0].stride, 3u);
  EXPECT_EQ(motion[1].bytes, a.flag.data());
  EXPECT_EQ(motion[1].stride, 1u);
  const auto bonds = a.fields.group(HaloGroup::bonds);
  ASSERT_EQ(bonds.size(), 3u);
  for (int c = 0; c < 3; ++c)
    EXPECT_EQ(bonds[c].values, a.v[c].data());
  EXPECT_TRUE(a.fields.group(HaloGroup::kinematics).empty());
  EXPECT_THROW(a.fields.carry("body", HaloGroup::motion), std::logic_error); // int
  EXPECT_THROW(a.fields.carry("psi", HaloGroup::motion), std::logic_error);  // not declared
}
