// The HTML page of the report: one self-contained file (inline CSS, inline SVG plots,
// pictures as data URIs; no script, no network), readable from disk in any browser.
#pragma once

#include <string>
#include <vector>

namespace swimcap::processing::pipeline {

class HtmlPage {
 public:
  explicit HtmlPage(std::string title) : title_(std::move(title)) {}
  /// A section with a heading and HTML content (caller escapes its text).
  void Section(const std::string& heading, const std::string& html);
  std::string Render() const;

 private:
  std::string title_;
  std::vector<std::pair<std::string, std::string>> sections_;
};

/// Standard base64 (RFC 4648) of `data`, for data URIs.
std::string Base64(const std::vector<unsigned char>& data);

}  // namespace swimcap::processing::pipeline
