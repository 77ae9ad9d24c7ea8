// The restricted unpickler: numpy's exact bytes, plain values at every protocol, and hostile
// streams (foreign globals, truncation, lying lengths, stack/mark/memo abuse, deep nesting).
#include "pickle.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "affordbench/core/error.h"
#include "dataset/pickle_writer.h"

namespace affordbench {
namespace {

using namespace std::string_literals;
using pickle::DType;
using pickle::Kind;
using testing::DumpPickle;
using ::testing::HasSubstr;
using testing::Py;

// np.arange(6, dtype=np.float32).reshape(2, 3), pickled by Debian's python3 3.11 + numpy 1.24
// (pickle.dumps(a, protocol=P)).
const std::string kNumpyP0 =
    "cnumpy.core.multiarray\x0a_reconstruct\x0ap0\x0a(cnumpy\x0andarray\x0ap1\x0a(I0\x0atp2\x0a"
    "c_codecs\x0a"
    "encode\x0ap3\x0a(Vb\x0ap4\x0aVlatin1\x0ap5\x0atp6\x0aRp7\x0atp8\x0aRp9\x0a(I1\x0a(I2\x0aI3\x0a"
    "tp10\x0a"
    "cnumpy\x0a"
    "dtype\x0ap11\x0a(Vf4\x0ap12\x0aI00\x0aI01\x0atp13\x0aRp14\x0a(I3\x0aV<\x0ap15\x0aNNNI-1\x0a"
    "I-1\x0aI0\x0atp16\x0a"
    "bI00\x0ag3\x0a(V\x5cu0000\x5cu0000\x5cu0000\x5cu0000\x5cu0000\x5cu0000\x80?\x5cu0000\x5cu0000"
    "\x5cu0000@\x5cu0000\x5cu0000@@\x5cu0000\x5cu0000\x80@\x5cu0000\x5cu0000\xa0@\x0ap17\x0ag5\x0a"
    "tp18\x0aRp19\x0atp20\x0a"
    "b."s;
const std::string kNumpyP2 =
    "\x80\x02"
    "cnumpy.core.multiarray\x0a_reconstruct\x0aq\x00"
    "cnumpy\x0andarray\x0aq\x01K\x00\x85q\x02"
    "c_codecs\x0a"
    "encode\x0aq\x03X\x01\x00\x00\x00"
    "bq\x04X\x06\x00\x00\x00latin1q\x05\x86q\x06Rq\x07\x87q\x08Rq\x09(K\x01K\x02K\x03\x86q\x0a"
    "cnumpy\x0a"
    "dtype\x0aq\x0bX\x02\x00\x00\x00"
    "f4q\x0c\x89\x88\x87q\x0dRq\x0e(K\x03X\x01\x00\x00\x00<q\x0fNNNJ\xff\xff\xff\xffJ\xff\xff\xff"
    "\xffK\x00tq\x10"
    "b\x89h\x03X\x1b\x00\x00\x00\x00\x00\x00\x00\x00\x00\xc2\x80?\x00\x00\x00@\x00\x00@@\x00\x00"
    "\xc2\x80@\x00\x00\xc2\xa0@q\x11h\x05\x86q\x12Rq\x13tq\x14"
    "b."s;
const std::string kNumpyP4 =
    "\x80\x04\x95\xa2\x00\x00\x00\x00\x00\x00\x00\x8c\x15numpy.core.multiarray\x94\x8c\x0c_"
    "reconstruct\x94\x93\x94\x8c\x05numpy\x94\x8c\x07ndarray\x94\x93\x94K\x00\x85\x94"
    "C\x01"
    "b\x94\x87\x94R\x94(K\x01K\x02K\x03\x86\x94h\x03\x8c\x05"
    "dtype\x94\x93\x94\x8c\x02"
    "f4\x94\x89\x88\x87\x94R\x94(K\x03\x8c\x01<\x94NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00t\x94"
    "b\x89"
    "C\x18\x00\x00\x00\x00\x00\x00\x80?\x00\x00\x00@\x00\x00@@\x00\x00\x80@\x00\x00\xa0@\x94t\x94"
    "b."s;
const std::string kNumpyP5 =
    "\x80\x05\x95\x8d\x00\x00\x00\x00\x00\x00\x00\x8c\x12numpy.core.numeric\x94\x8c\x0b_"
    "frombuffer\x94\x93\x94(\x96\x18\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x80?\x00"
    "\x00\x00@\x00\x00@@\x00\x00\x80@\x00\x00\xa0@\x94\x8c\x05numpy\x94\x8c\x05"
    "dtype\x94\x93\x94\x8c\x02"
    "f4\x94\x89\x88\x87\x94R\x94(K\x03\x8c\x01<\x94NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00t\x94"
    "bK\x02K\x03\x86\x94\x8c\x01"
    "C\x94t\x94R\x94."s;
// {'k': [np.array([1, 0], dtype=np.int64), np.ones((2, 2), order='F')]}, protocol 2: the dtype
// string '<' is shared through the memo (h\x12) and the second array is Fortran-ordered.
const std::string kNumpyDictP2 =
    "\x80\x02}q\x00X\x01\x00\x00\x00kq\x01]q\x02(cnumpy.core.multiarray\x0a_reconstruct\x0aq\x03"
    "cnumpy\x0andarray\x0aq\x04K\x00\x85q\x05"
    "c_codecs\x0a"
    "encode\x0aq\x06X\x01\x00\x00\x00"
    "bq\x07X\x06\x00\x00\x00latin1q\x08\x86q\x09Rq\x0a\x87q\x0bRq\x0c(K\x01K\x02\x85q\x0d"
    "cnumpy\x0a"
    "dtype\x0aq\x0eX\x02\x00\x00\x00i8q\x0f\x89\x88\x87q\x10Rq\x11(K\x03X\x01\x00\x00\x00<q\x12NNN"
    "J\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00tq\x13"
    "b\x89h\x06X\x10\x00\x00\x00\x01\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00q"
    "\x14h\x08\x86q\x15Rq\x16tq\x17"
    "bh\x03h\x04K\x00\x85q\x18h\x0a\x87q\x19Rq\x1a(K\x01K\x02K\x02\x86q\x1bh\x0eX\x02\x00\x00\x00"
    "f8q\x1c\x89\x88\x87q\x1dRq\x1e(K\x03h\x12NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00tq\x1f"
    "b\x88h\x06X$\x00\x00\x00\x00\x00\x00\x00\x00\x00\xc3\xb0?\x00\x00\x00\x00\x00\x00\xc3\xb0?"
    "\x00\x00\x00\x00\x00\x00\xc3\xb0?\x00\x00\x00\x00\x00\x00\xc3\xb0?q h\x08\x86q!Rq\x22tq#bes."s;

pickle::Document Parse(const std::string& bytes, const pickle::Limits& limits = {}) {
  return pickle::Parse(bytes, "test.pkl", limits);
}

// The InputError message of parsing `bytes`, or "" if it parsed.
std::string ParseError(const std::string& bytes, const pickle::Limits& limits = {}) {
  try {
    Parse(bytes, limits);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

std::vector<double> Values(const pickle::NdArray& a) {
  std::vector<double> out;
  for (int64_t i = 0; i < a.numel(); ++i) out.push_back(a.At(static_cast<size_t>(i)));
  return out;
}

Py Arange2x3() { return Py::ArrayOf<float>("f4", {2, 3}, {0, 1, 2, 3, 4, 5}); }

TEST(Pickle, ReadsNumpyFloat32ArrayAtProtocols0To5) {
  for (const std::string* bytes : {&kNumpyP0, &kNumpyP2, &kNumpyP4, &kNumpyP5}) {
    const pickle::Document doc = Parse(*bytes);
    ASSERT_TRUE(doc.root().Is(Kind::kNdarray));
    const pickle::NdArray& a = doc.root().array();
    EXPECT_EQ(a.dtype, DType::kFloat32);
    EXPECT_EQ(a.shape, (std::vector<int64_t>{2, 3}));
    EXPECT_EQ(Values(a), (std::vector<double>{0, 1, 2, 3, 4, 5}));
  }
}

TEST(Pickle, TestWriterEmitsExactlyNumpysBytes) {
  EXPECT_EQ(DumpPickle(Arange2x3(), 2), kNumpyP2);
  EXPECT_EQ(DumpPickle(Arange2x3(), 4), kNumpyP4);
  EXPECT_EQ(DumpPickle(Arange2x3(), 5), kNumpyP5);
}

TEST(Pickle, SharedMemoDtypeAndFortranOrderFromNumpy) {
  const pickle::Document doc = Parse(kNumpyDictP2);
  const pickle::Value* list = doc.root().Find("k");
  ASSERT_NE(list, nullptr);
  ASSERT_EQ(list->items().size(), 2u);
  const pickle::NdArray& ints = list->items()[0]->array();
  EXPECT_EQ(ints.dtype, DType::kInt64);
  EXPECT_EQ(Values(ints), (std::vector<double>{1, 0}));
  const pickle::NdArray& ones = list->items()[1]->array();
  EXPECT_EQ(ones.dtype, DType::kFloat64);
  EXPECT_EQ(Values(ones), (std::vector<double>{1, 1, 1, 1}));
}

TEST(Pickle, FortranArraysAreReorderedToCOrder) {
  // Column-major [[1, 2, 3], [4, 5, 6]] is stored as 1 4 2 5 3 6.
  Py f = Py::ArrayOf<double>("f8", {2, 3}, {1, 4, 2, 5, 3, 6});
  f.fortran = true;
  for (int protocol : {2, 4, 5}) {
    const pickle::Document doc = Parse(DumpPickle(f, protocol));
    EXPECT_EQ(Values(doc.root().array()), (std::vector<double>{1, 2, 3, 4, 5, 6}))
        << "protocol " << protocol;
  }
}

TEST(Pickle, EverySupportedDtypeKeepsItsValues) {
  const Py list = Py::List({
      Py::ArrayOf<uint8_t>("b1", {3}, {1, 0, 1}),
      Py::ArrayOf<uint8_t>("u1", {2}, {0, 255}),
      Py::ArrayOf<int32_t>("i4", {2}, {-7, 1 << 30}),
      Py::ArrayOf<int64_t>("i8", {1, 2}, {-1, int64_t{1} << 40}),
      Py::ArrayOf<float>("f4", {1}, {0.25f}),
      Py::ArrayOf<double>("f8", {2, 1, 1}, {-2.5, 1e300}),
      Py::ArrayOf<float>("f4", {0, 3}, {}),
  });
  for (int protocol : {2, 3, 4, 5}) {
    const pickle::Document doc = Parse(DumpPickle(list, protocol));
    const auto& items = doc.root().items();
    ASSERT_EQ(items.size(), 7u);
    EXPECT_EQ(items[0]->array().dtype, DType::kBool);
    EXPECT_EQ(Values(items[0]->array()), (std::vector<double>{1, 0, 1}));
    EXPECT_EQ(Values(items[1]->array()), (std::vector<double>{0, 255}));
    EXPECT_EQ(Values(items[2]->array()), (std::vector<double>{-7, 1 << 30}));
    EXPECT_EQ(Values(items[3]->array()), (std::vector<double>{-1, std::ldexp(1.0, 40)}));
    EXPECT_EQ(Values(items[4]->array()), (std::vector<double>{0.25}));
    EXPECT_EQ(items[5]->array().shape, (std::vector<int64_t>{2, 1, 1}));
    EXPECT_EQ(Values(items[5]->array()), (std::vector<double>{-2.5, 1e300}));
    EXPECT_EQ(items[6]->array().numel(), 0);
    EXPECT_EQ(items[6]->array().Describe(), "float32 (0, 3)");
  }
}

TEST(Pickle, PlainValuesRoundTripAtProtocols2To5) {
  const Py value = Py::Dict({
      {Py::Str("none"), Py::None()},
      {Py::Str("flags"), Py::Tuple({Py::Bool(true), Py::Bool(false)})},
      {Py::Str("ints"),
       Py::List({Py::Int(0), Py::Int(255), Py::Int(65535), Py::Int(-1), Py::Int(int64_t{1} << 40),
                 Py::Int(std::numeric_limits<int64_t>::min())})},
      {Py::Str("float"), Py::Float(-0.125)},
      {Py::Str("caf\xc3\xa9 \xf0\x9f\x98\x80"), Py::Bytes("\x00\xff\x80 ok"s)},
      {Py::Str("empty"), Py::Tuple({Py::Bytes(""), Py::Str(""), Py::List({}), Py::Dict({})})},
      {Py::Int(7), Py::Tuple({Py::Int(1), Py::Int(2), Py::Int(3), Py::Int(4)})},
  });
  for (int protocol : {2, 3, 4, 5}) {
    SCOPED_TRACE("protocol " + std::to_string(protocol));
    const pickle::Document doc = Parse(DumpPickle(value, protocol));
    const pickle::Value& root = doc.root();
    ASSERT_TRUE(root.Is(Kind::kDict));
    EXPECT_TRUE(root.Find("none")->Is(Kind::kNone));
    EXPECT_TRUE(root.Find("flags")->items()[0]->bool_value());
    EXPECT_FALSE(root.Find("flags")->items()[1]->bool_value());
    const auto& ints = root.Find("ints")->items();
    ASSERT_EQ(ints.size(), 6u);
    EXPECT_EQ(ints[2]->int_value(), 65535);
    EXPECT_EQ(ints[3]->int_value(), -1);
    EXPECT_EQ(ints[4]->int_value(), int64_t{1} << 40);
    EXPECT_EQ(ints[5]->int_value(), std::numeric_limits<int64_t>::min());
    EXPECT_EQ(root.Find("float")->number(), -0.125);
    const pickle::Value* bytes = root.Find("caf\xc3\xa9 \xf0\x9f\x98\x80");
    ASSERT_NE(bytes, nullptr);
    EXPECT_TRUE(bytes->Is(Kind::kBytes));
    EXPECT_EQ(bytes->text(), "\x00\xff\x80 ok"s);
    const auto& empty = root.Find("empty")->items();
    EXPECT_TRUE(empty[0]->Is(Kind::kBytes));
    EXPECT_EQ(empty[0]->text(), "");
    EXPECT_TRUE(empty[1]->Is(Kind::kStr));
    EXPECT_EQ(root.dict_items().back().second->items().size(), 4u);
  }
}

TEST(Pickle, ManyArraysShareOneDtypeThroughLongMemoIndices) {
  std::vector<Py> arrays;
  for (int i = 0; i < 300; ++i) arrays.push_back(Py::ArrayOf<float>("f4", {1}, {float(i)}));
  for (int protocol : {2, 4}) {
    const std::string bytes = DumpPickle(Py::List(arrays), protocol);
    if (protocol == 2) {
      ASSERT_NE(bytes.find('j'), std::string::npos);  // LONG_BINGET used
    }
    const pickle::Document doc = Parse(bytes);
    ASSERT_EQ(doc.root().items().size(), 300u);
    EXPECT_EQ(doc.root().items()[299]->array().At(0), 299.0);
  }
}

TEST(Pickle, NumpyScalarsAndNumpy2ModuleNames) {
  // np.float32(1.5) at protocol 4, then the same with numpy 2's numpy._core spelling.
  const std::string scalar =
      "\x80\x04\x8c\x15numpy.core.multiarray\x94\x8c\x06scalar\x94\x93\x94\x8c\x05numpy\x94\x8c"
      "\x05"
      "dtype\x94\x93\x94\x8c\x02"
      "f4\x94\x89\x88\x87\x94R\x94(K\x03\x8c\x01<\x94NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00t"
      "\x94"
      "bC\x04\x00\x00\xc0?\x94\x86\x94R\x94."s;
  const pickle::Document doc = Parse(scalar);
  EXPECT_TRUE(doc.root().array().shape.empty());
  EXPECT_EQ(doc.root().array().At(0), 1.5);

  std::string numpy2 = kNumpyP4;
  numpy2.replace(numpy2.find("\x8c\x15numpy.core.multiarray"), 23,
                 "\x8c\x16numpy._core.multiarray");
  numpy2[3] = static_cast<char>(numpy2[3] + 1);  // frame length
  EXPECT_EQ(Values(Parse(numpy2).root().array()), (std::vector<double>{0, 1, 2, 3, 4, 5}));
}

TEST(Pickle, NumpyStringScalarsBecomeStrAndBytes) {
  // [np.str_('a\xe9'), np.bytes_(b'xy')], protocol 4 (numpy 1.24), e.g. ids taken from arrays.
  const std::string bytes =
      "\x80\x04\x95\x92\x00\x00\x00\x00\x00\x00\x00]\x94(\x8c\x15numpy.core.multiarray\x94\x8c"
      "\x06scalar\x94\x93\x94\x8c\x05numpy\x94\x8c\x05"
      "dtype\x94\x93\x94\x8c\x02U2\x94\x89\x88\x87\x94R\x94(K\x03\x8c\x01<"
      "\x94NNNK\x08K\x04K\x08t\x94"
      "bC\x08"
      "a\x00\x00\x00\xe9\x00\x00\x00\x94\x86\x94R\x94h\x03h\x06\x8c\x02S2\x94\x89\x88\x87\x94R\x94("
      "K"
      "\x03\x8c\x01|\x94NNNK\x02K\x01K\x00t\x94"
      "bC\x02xy\x94\x86\x94R\x94"
      "e."s;
  const pickle::Document doc = Parse(bytes);
  ASSERT_EQ(doc.root().items().size(), 2u);
  EXPECT_TRUE(doc.root().items()[0]->Is(Kind::kStr));
  EXPECT_EQ(doc.root().items()[0]->text(), "a\xc3\xa9");
  EXPECT_TRUE(doc.root().items()[1]->Is(Kind::kBytes));
  EXPECT_EQ(doc.root().items()[1]->text(), "xy");
  // String *arrays* stay unsupported.
  Py strings = Py::Array("U2", {1}, std::string(8, 'a'));
  EXPECT_THAT(ParseError(DumpPickle(strings, 4)), HasSubstr("string arrays"));
}

TEST(Pickle, TextOpcodesOfProtocol0AndPython2Strings) {
  const pickle::Document doc = Parse("(lp0\nF1.5\naL12L\naI-3\naI01\naS'a\\x00b\\n'\np1\na."s);
  const auto& items = doc.root().items();
  ASSERT_EQ(items.size(), 5u);
  EXPECT_EQ(items[0]->number(), 1.5);
  EXPECT_EQ(items[1]->int_value(), 12);
  EXPECT_EQ(items[2]->int_value(), -3);
  EXPECT_TRUE(items[3]->Is(Kind::kBool));
  EXPECT_EQ(items[4]->text(), "a\0b\n"s);
  // Python 3 writes protocol-0 text as raw-unicode-escape.
  EXPECT_EQ(Parse("Va\\u005cb\\u000ac\\u1234\\U0001f600\xe9\np0\n."s).root().text(),
            "a\\b\nc\xe1\x88\xb4\xf0\x9f\x98\x80\xc3\xa9");
}

TEST(Pickle, DictKeysFollowPythonEquality) {
  // {1: 'a', True: 'b'} is one entry in Python; later SETITEMs win.
  const pickle::Document doc = Parse(
      "\x80\x02}(K\x01X\x01\x00\x00\x00"
      "a\x88X\x01\x00\x00\x00"
      "bu."s);
  ASSERT_EQ(doc.root().dict_items().size(), 1u);
  EXPECT_EQ(doc.root().dict_items()[0].second->text(), "b");
  EXPECT_THAT(ParseError("\x80\x02}]K\x01s."s), HasSubstr("unhashable dict key of type list"));
  // Equal tuples are one key even as distinct objects: {(1, (2,)): 'a', (1.0, (2,)): 'b'}.
  const pickle::Document tuples = Parse(
      "\x80\x02}(K\x01K\x02\x85\x86N"
      "G\x3f\xf0\x00\x00\x00\x00\x00\x00K\x02\x85\x86\x88u."s);
  ASSERT_EQ(tuples.root().dict_items().size(), 1u);
  EXPECT_TRUE(tuples.root().dict_items()[0].second->bool_value());
}

TEST(Pickle, SharedTupleKeysCostLinearWork) {
  // Found by fuzz_pickle (a timeout): t1 = (t0, t0), t2 = (t1, t1), ... as a dict key spelled
  // 2^60 leaves out when keys were plain strings.
  std::string doubling = "\x80\x02})"s;
  for (int i = 0; i < 60; ++i) doubling += "2\x86";
  doubling += "Ns.";
  EXPECT_EQ(ParseError(doubling), "");
}

// ---- hostile streams ----

TEST(Pickle, RefusesForeignGlobalsNamingFileAndGlobal) {
  struct Case {
    std::string bytes;
    std::string global;
  };
  const std::vector<Case> cases = {
      {"cos\nsystem\n(S'touch /tmp/pwned'\ntR."s, "os.system"},
      {"cposix\nsystem\n(S'id'\ntR."s, "posix.system"},
      {"\x80\x04\x8c\x08"
       "builtins\x8c\x04"
       "eval\x93\x8c\x04"
       "1+1\x85R."s,
       "builtins.eval"},
      {"\x80\x02"
       "csubprocess\nPopen\n]X\x02\x00\x00\x00ls\x85R."s,
       "subprocess.Popen"},
      {"(S'ls'\nios\nsystem\n."s, "os.system"},  // INST
      {"\x80\x02"
       "cnumpy\nload\nX\x01\x00\x00\x00x\x85R."s,
       "numpy.load"},  // numpy, but not data
      {"\x80\x02"
       "cbuiltins\ngetattr\n."s,
       "builtins.getattr"},
  };
  for (const Case& c : cases) {
    const std::string message = ParseError(c.bytes);
    EXPECT_THAT(message, HasSubstr("test.pkl")) << c.global;
    EXPECT_THAT(message, HasSubstr("refuses global '" + c.global + "'"));
    EXPECT_THAT(message, HasSubstr("nothing was imported or executed"));
  }
}

TEST(Pickle, RefusesObjectConstructionAndExternalReferences) {
  EXPECT_THAT(ParseError("\x80\x02"
                         "cnumpy\nndarray\n)\x81."s),
              HasSubstr("object construction"));
  EXPECT_THAT(ParseError("\x80\x02\x82\x01."s), HasSubstr("extension"));
  EXPECT_THAT(ParseError("Pfoo\n."s), HasSubstr("persistent"));
  EXPECT_THAT(ParseError("\x80\x05\x97."s), HasSubstr("out-of-band"));
  // REDUCE of something that is not an allowed global, and BUILD on plain data.
  EXPECT_THAT(ParseError("\x80\x02N)R."s), HasSubstr("REDUCE calls None"));
  EXPECT_THAT(ParseError("\x80\x02]}b."s), HasSubstr("BUILD (set object state) on list"));
  // _reconstruct of a class other than ndarray (bytes is an allowed global, but no array).
  EXPECT_THAT(ParseError("\x80\x02"
                         "cnumpy.core.multiarray\n_reconstruct\n"
                         "c__builtin__\nbytes\nK\x00\x85"
                         "C\x01"
                         "b\x87R."s),
              HasSubstr("only numpy.ndarray"));
}

TEST(Pickle, EveryTruncationIsACleanError) {
  const std::string full = DumpPickle(
      Py::List({Arange2x3(), Py::Dict({{Py::Str("x"), Py::Float(1)}}), Py::Str("tail")}), 4);
  for (size_t n = 0; n < full.size(); ++n) {
    const std::string message = ParseError(full.substr(0, n));
    EXPECT_THAT(message, HasSubstr("test.pkl: byte ")) << "prefix " << n;
  }
  EXPECT_THAT(ParseError(kNumpyP2.substr(0, 100)), HasSubstr("truncated"));
}

TEST(Pickle, HugeDeclaredLengthsFailBeforeAllocating) {
  EXPECT_THAT(ParseError("\x80\x04\x8d\x00\x00\x00\x00\x00\x00\x00\x40."s),
              HasSubstr("declares 4611686018427387904 bytes of text but only 1 remain"));
  EXPECT_THAT(ParseError("\x80\x03"
                         "B\xff\xff\xff\xff"
                         "abc."s),
              HasSubstr("declares 4294967295"));
  EXPECT_THAT(ParseError("\x80\x05\x96\xff\xff\xff\xff\xff\xff\xff\x7f."s), HasSubstr("declares"));
  EXPECT_THAT(ParseError("\x80\x02\x8b\xff\xff\xff\x7f."s), HasSubstr("declares"));
  EXPECT_THAT(ParseError("\x80\x02\x8b\xff\xff\xff\xff."s), HasSubstr("negative length"));
  EXPECT_THAT(ParseError("\x80\x04\x95\xff\xff\xff\xff\x00\x00\x00\x00N."s), HasSubstr("frame"));
  // An array whose shape promises 8 GB but whose data has 24 bytes.
  Py liar = Arange2x3();
  liar.shape = {1000000000, 2};
  EXPECT_THAT(ParseError(DumpPickle(liar, 4)), HasSubstr("declares 8000000000 bytes"));
  liar.shape = {int64_t{1} << 40, int64_t{1} << 40};
  EXPECT_THAT(ParseError(DumpPickle(liar, 5)), HasSubstr("overflows"));
  liar.shape = {-1, 6};
  EXPECT_THAT(ParseError(DumpPickle(liar, 2)), HasSubstr("negative array dimension"));
}

TEST(Pickle, StackAndMarkMisuseAreErrors) {
  EXPECT_THAT(ParseError("\x80\x02"
                         "a."s),
              HasSubstr("stack underflow"));
  EXPECT_THAT(ParseError("."s), HasSubstr("stack underflow"));
  EXPECT_THAT(ParseError("\x80\x02t."s), HasSubstr("needs a MARK"));
  EXPECT_THAT(ParseError("\x80\x02"
                         "1."s),
              HasSubstr("needs a MARK"));
  EXPECT_THAT(ParseError("\x80\x02]("s + "a."), HasSubstr("stack underflow"));  // below a MARK
  EXPECT_THAT(ParseError("\x80\x02NN."s), HasSubstr("left on the stack"));
  EXPECT_THAT(ParseError("\x80\x02(N."s), HasSubstr("left on the stack"));
  EXPECT_THAT(ParseError("\x80\x02}(N"
                         "u."s),
              HasSubstr("odd number"));
  pickle::Limits limits;
  limits.max_marks = 10;
  EXPECT_THAT(ParseError(std::string(11, '('), limits), HasSubstr("open MARKs"));
  limits.max_stack = 100;
  EXPECT_THAT(ParseError(std::string(101, 'N'), limits), HasSubstr("stack deeper than 100"));
}

TEST(Pickle, MemoAbuseIsAnError) {
  EXPECT_THAT(ParseError("\x80\x02h\x05."s), HasSubstr("memo entry 5 is not defined"));
  EXPECT_THAT(ParseError("\x80\x02q\x00."s), HasSubstr("stack underflow"));
  EXPECT_THAT(ParseError("g-1\n."s), HasSubstr("bad memo index"));
  // One 1 MB text re-encoded to bytes 20 times through the memo: stopped by the byte budget.
  std::string amplifier =
      "\x80\x02"
      "c_codecs\nencode\nq\x00X\x00\x00\x10\x00"s;
  amplifier += std::string(1 << 20, 'a');
  amplifier += "q\x01X\x06\x00\x00\x00latin1q\x02]("s;
  for (int i = 0; i < 20; ++i) amplifier += "h\x00h\x01h\x02\x86R"s;
  amplifier += "e.";
  pickle::Limits limits;
  limits.max_materialised_bytes = 8u << 20;
  EXPECT_THAT(ParseError(amplifier, limits), HasSubstr("would create more than 8388608 bytes"));
}

TEST(Pickle, DeepNestingAndCyclesAreRejected) {
  // ((((),),),...) 100 levels deep, and 100 lists appended into each other.
  EXPECT_THAT(ParseError("\x80\x02)" + std::string(100, '\x85') + "."),
              HasSubstr("nested deeper than 64"));
  EXPECT_THAT(ParseError("\x80\x02" + std::string(100, ']') + std::string(99, 'a') + "."),
              HasSubstr("nested deeper than 64"));
  // A list that contains itself: ] DUP APPEND.
  EXPECT_THAT(ParseError("\x80\x02]2a."s), HasSubstr("contains itself"));
  // Nesting built through memo aliasing: the outer list is filled first and the chain inside
  // it grows afterwards, which only the final tree check can see.
  std::string alias =
      "\x80\x02]q\x00"
      "0"s;
  for (int i = 0; i < 70; ++i) {
    alias += "h"s + char(i) + "]q" + char(i + 1) + "a0";
  }
  EXPECT_THAT(ParseError(alias + "h\x00."s), HasSubstr("nested deeper than 64"));
  // 60 levels are fine.
  EXPECT_EQ(ParseError("\x80\x02)" + std::string(60, '\x85') + "."), "");
}

TEST(Pickle, ArrayWithoutItsBuildStateIsRefused) {
  // Found by fuzz_pickle: _reconstruct(ndarray, (0,), b'b') with no BUILD after it left an array
  // that claimed one element and held no bytes.
  const std::string no_build =
      "\x80\x02"
      "cnumpy.core.multiarray\n_reconstruct\ncnumpy\nndarray\nK\x00\x85"
      "C\x01"
      "b\x87R]"
      "\x86."s;
  EXPECT_THAT(ParseError(no_build), HasSubstr("BUILD after _reconstruct is missing"));
}

TEST(Pickle, UnsupportedDataIsNamed) {
  EXPECT_THAT(ParseError("\x80\x02\xff."s), HasSubstr("unknown opcode 0xff"));
  EXPECT_THAT(ParseError("\x80\x06N."s), HasSubstr("unsupported pickle protocol 6"));
  EXPECT_THAT(ParseError("\x80\x02\x8a\x09\x00\x00\x00\x00\x00\x00\x00\x00\x01."s),
              HasSubstr("does not fit in 64 bits"));
  EXPECT_THAT(ParseError("\x80\x04\x8f."s), HasSubstr("sets are not supported"));
  EXPECT_THAT(ParseError("\x80\x02X\x02\x00\x00\x00\xc3(."s), HasSubstr("not valid UTF-8"));
  Py complex128 = Arange2x3();
  complex128.dtype_code = "c16";
  EXPECT_THAT(ParseError(DumpPickle(complex128, 4)),
              HasSubstr("numpy dtype 'c16' is not supported"));
  std::string big_endian = kNumpyP4;
  big_endian[big_endian.find("\x8c\x01<") + 2] = '>';
  EXPECT_THAT(ParseError(big_endian), HasSubstr("big-endian numpy arrays are not supported"));
}

TEST(Pickle, FileErrorsNameThePath) {
  try {
    pickle::ParseFile("/nonexistent/full_shape_release.pkl");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/full_shape_release.pkl: cannot open"));
  }
}

}  // namespace
}  // namespace affordbench
