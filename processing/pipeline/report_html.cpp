#include "processing/pipeline/report_html.h"

namespace swimcap::processing::pipeline {
namespace {

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else out += c;
  }
  return out;
}

constexpr const char* kStyle = R"(
body { font-family: sans-serif; margin: 2em auto; max-width: 1250px; color: #222; line-height: 1.4; }
h1 { border-bottom: 2px solid #1f77b4; padding-bottom: .2em; }
h2 { margin-top: 2em; border-bottom: 1px solid #ccc; }
nav a { margin-right: 1em; }
table { border-collapse: collapse; margin: .6em 0; font-size: 90%; }
th, td { border: 1px solid #ccc; padding: 2px 8px; text-align: right; }
th { background: #f0f4f8; }
table.summary th { text-align: left; }
table.summary td { text-align: left; }
figure { margin: 1em 0; }
figure svg { max-width: 100%; height: auto; }
figcaption { font-size: 88%; color: #555; }
.overlays { display: flex; flex-wrap: wrap; gap: 8px; }
.overlays figure { margin: 0; }
.missing { color: #a00; }
code { font-size: 80%; word-break: break-all; }
)";

}  // namespace

void HtmlPage::Section(const std::string& heading, const std::string& html) { sections_.emplace_back(heading, html); }

std::string HtmlPage::Render() const {
  std::string out = "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" + Escape(title_) +
                    "</title><style>" + kStyle + "</style></head><body>\n<h1>" + Escape(title_) + "</h1>\n<nav>";
  for (std::size_t i = 0; i < sections_.size(); ++i)
    out += "<a href=\"#s" + std::to_string(i) + "\">" + Escape(sections_[i].first) + "</a>";
  out += "</nav>\n";
  for (std::size_t i = 0; i < sections_.size(); ++i)
    out += "<section id=\"s" + std::to_string(i) + "\"><h2>" + Escape(sections_[i].first) + "</h2>\n" +
           sections_[i].second + "\n</section>\n";
  out += "<footer><p>swimcap-process run — plots by gnuplot; this file needs no network.</p></footer></body></html>\n";
  return out;
}

std::string Base64(const std::vector<unsigned char>& data) {
  static constexpr char kTable[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((data.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < data.size(); i += 3) {
    const unsigned v = (data[i] << 16) | (data[i + 1] << 8) | data[i + 2];
    out += kTable[(v >> 18) & 63];
    out += kTable[(v >> 12) & 63];
    out += kTable[(v >> 6) & 63];
    out += kTable[v & 63];
  }
  if (i + 1 == data.size()) {
    const unsigned v = data[i] << 16;
    out += kTable[(v >> 18) & 63];
    out += kTable[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == data.size()) {
    const unsigned v = (data[i] << 16) | (data[i + 1] << 8);
    out += kTable[(v >> 18) & 63];
    out += kTable[(v >> 12) & 63];
    out += kTable[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

}  // namespace swimcap::processing::pipeline
