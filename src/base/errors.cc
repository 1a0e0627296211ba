#include <shard/base/errors.h>

namespace shard
{
  namespace
  {
    std::string
    compose(const std::string &file, const std::string &key, const std::string &what)
    {
      std::string message;
      if (!file.empty())
        message += file + ": ";
      if (!key.empty())
        message += "key '" + key + "': ";
      return message + what;
    }
  } // namespace

  InputError::InputError(const std::string &file_, const std::string &key_, const std::string &what)
    : std::runtime_error(compose(file_, key_, what))
    , file(file_)
    , key(key_)
    , reason(what)
  {}
} // namespace shard
