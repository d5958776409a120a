// libbsdf-tool: a small command-line front end to libbsdf (github.com/KimuraRyo/libbsdf),
// used by gonio as an independent peer for cross-checks. It is not part of gonio and gonio
// never links it; it is built by build.sh against a libbsdf checkout outside the repository.
//
// Subcommands
//   eval    FILE PAIRS.csv   evaluate the BRDF/BTDF of FILE at direction pairs (gonio convention)
//   convert IN OUT           read IN, write OUT with libbsdf's writer chosen by OUT's extension
//   info    FILE             print parameterization, axes (degrees), channels, value statistics
//
// ---------------------------------------------------------------------------------------------
// Direction conventions (worked out from libbsdf's sources; see README.md for the derivation)
//
// gonio: n = +z, wi = unit vector from the surface TOWARDS THE LIGHT, wo = unit vector towards
// the viewer. Reflection needs wi.z > 0 and wo.z > 0, otherwise the BRDF is 0.
//
// libbsdf: lb::Brdf::getSpectrum(inDir, outDir). Both vectors point AWAY from the surface, in
// the upper hemisphere (z > 0). inDir is the incoming direction expressed as the direction from
// the surface towards the source: SphericalCoordinateSystem::toXyz(inTheta, inPhi) =
// (sin t cos p, sin t sin p, cos t), and the specular direction of its specular coordinate
// system (specTheta = 0) is (-inDir.x, -inDir.y, inDir.z), i.e. the mirror image of inDir.
// So libbsdf's inDir is gonio's wi and libbsdf's outDir is gonio's wo, with no sign flips:
//     BRDF:  f = brdf->getSpectrum(inDir = wi, outDir = wo)
// Its specular coordinate system is the same as gonio's section 1 frame:
//     inTheta = sigma, inPhi = psi (atan2(wi.y, wi.x) in [0, 2pi)),
//     specTheta = theta (angle from the mirror direction r), specPhi = phi with phi = 0 tilting
//     wo from r towards the normal (local x axis rotated by inTheta about y = gonio e1,
//     local y axis rotated by inPhi about z = gonio e2 = (-sin psi, cos psi, 0)).
//
// BTDF (DDT files, Zemax/SSDD files with ScatterType BTDF / DATA_TYPE btdf): libbsdf stores the
// table like a BRDF and evaluates it through lb::Btdf::getSpectrum(inDir, outDir), which calls
// the BRDF with (x, y, |z|) for both vectors: the transmitted outDir (z < 0) is folded into the
// upper hemisphere. Hence in gonio terms: wi.z > 0 towards the light, wo.z < 0 towards a viewer
// below the surface, and
//     BTDF:  f = brdf->getSpectrum(inDir = wi, outDir = (wo.x, wo.y, -wo.z))
// specTheta = 0 is then the straight-through direction wo = -wi (no refraction), unless the file
// has specular offsets ("sigmaT" in DDT, PARAM4_LIST in SSDD), which move the centre to inTheta +
// offset; specPhi = 0 tilts wo from -wi towards -n. Pairs that are not (wi.z > 0, wo.z < 0) give 0.
//
// What libbsdf does that gonio does not (see README.md): outside the knot range of an axis it
// extrapolates linearly (no clamping, no periodic wrap); it does not clamp negative values.
// Options --clamp-angles and --nonneg switch on gonio-like clamping for comparisons.
// ---------------------------------------------------------------------------------------------

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <libbsdf/Brdf/Brdf.h>
#include <libbsdf/Brdf/Bsdf.h>
#include <libbsdf/Brdf/Btdf.h>
#include <libbsdf/Brdf/DistortedSphericalCoordinatesBrdf.h>
#include <libbsdf/Brdf/HalfDifferenceCoordinatesBrdf.h>
#include <libbsdf/Brdf/LinearInterpolator.h>
#include <libbsdf/Brdf/Material.h>
#include <libbsdf/Brdf/SpecularCoordinatesBrdf.h>
#include <libbsdf/Brdf/SphericalCoordinatesBrdf.h>
#include <libbsdf/Common/Log.h>
#include <libbsdf/Common/Utility.h>
#include <libbsdf/Common/Version.h>
#include <libbsdf/Reader/ReaderUtility.h>
#include <libbsdf/Writer/DdrWriter.h>
#include <libbsdf/Writer/SdrWriter.h>
#include <libbsdf/Writer/SsddWriter.h>

namespace {

// libbsdf's logger writes to std::cout. main() points std::cout at stderr and keeps the real
// stdout here, so that CSV output is never mixed with library messages.
std::ostream* g_out = nullptr;

const char* kUsage =
    "usage: libbsdf-tool [-v|-q] COMMAND ...\n"
    "  eval FILE PAIRS.csv [--clamp-angles] [--nonneg] [--srgb] [--echo] [--angles]\n"
    "      PAIRS.csv lines: wix,wiy,wiz,wox,woy,woz (gonio convention; a non-numeric first\n"
    "      line is skipped). Prints a header line, then one CSV line per pair (1/sr).\n"
    "      --clamp-angles  clamp each libbsdf parameter to its knot range before interpolating\n"
    "                      (libbsdf itself extrapolates linearly past the end knots)\n"
    "      --nonneg        clamp the interpolated value to >= 0 (gonio does this)\n"
    "      --srgb          convert XYZ data to linear sRGB with libbsdf's xyzToSrgb\n"
    "      --echo          prefix each output line with the input pair\n"
    "      --angles        append libbsdf's four parameters (degrees) for each pair\n"
    "      --btdf          use the file's BTDF when it holds both (SSDD, LightTools)\n"
    "  specular FILE SIGMA_DEG...\n"
    "      The file's specular reflectance and transmittance (SDR/SDT, SSDD specular blocks)\n"
    "      at each incidence, by libbsdf's interpolation (it extrapolates past the end knots).\n"
    "      Prints a header line, then one CSV line per angle: kind,sigma_deg,values...\n"
    "  convert IN OUT [--arrange] [--binary]\n"
    "      OUT extension: .ddr/.ddt (lb::DdrWriter), .ssdd (lb::SsddWriter), .sdr/.sdt\n"
    "      (lb::SdrWriter: the input's specular reflectance / transmittance).\n"
    "      --arrange  apply lb::DdrWriter::arrange (what lbconv -arrangement does: add 0/90 deg\n"
    "                 knots by extrapolation, copy phi 0 to 360, fix energy conservation)\n"
    "      --binary   SSDD tabular data in binary instead of ASCII\n"
    "  info FILE\n"
    "  -v: show libbsdf info messages on stderr; -q: silence libbsdf entirely\n";

// ----------------------------------------------------------------------------- small helpers

std::string lower(std::string s)
{
    std::transform(s.begin(), s.end(), s.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return s;
}

bool endsWith(const std::string& s, const std::string& suffix)
{
    std::string ls = lower(s);
    return ls.size() >= suffix.size() &&
           ls.compare(ls.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string num(double v)
{
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    return buf;
}

std::string degreeList(const lb::Arrayd& radians)
{
    std::string s;
    for (int i = 0; i < radians.size(); ++i) {
        if (i) s += ' ';
        char buf[64];
        std::snprintf(buf, sizeof buf, "%.6g", radians[i] * 180.0 / M_PI);
        s += buf;
    }
    return s;
}

const char* fileTypeName(lb::FileType t)
{
    switch (t) {
        case lb::ASTM_FILE:          return "ASTM E1392";
        case lb::GCMS4_FILE:         return "GCMS-4 csv";
        case lb::INTEGRA_DDR_FILE:   return "Integra DDR";
        case lb::INTEGRA_DDT_FILE:   return "Integra DDT";
        case lb::INTEGRA_SDR_FILE:   return "Integra SDR";
        case lb::INTEGRA_SDT_FILE:   return "Integra SDT";
        case lb::LIGHTTOOLS_FILE:    return "LightTools BSDF";
        case lb::MERL_BINARY_FILE:   return "MERL binary";
        case lb::RGL_EPFL_BSDF_FILE: return "RGL-EPFL BSDF";
        case lb::SSDD_FILE:          return "SSDD";
        case lb::ZEMAX_FILE:         return "Zemax BSDF";
        default:                     return "unknown";
    }
}

const char* dataTypeName(lb::DataType t)
{
    switch (t) {
        case lb::BRDF_DATA:                   return "BRDF";
        case lb::BTDF_DATA:                   return "BTDF";
        case lb::SPECULAR_REFLECTANCE_DATA:   return "specular reflectance";
        case lb::SPECULAR_TRANSMITTANCE_DATA: return "specular transmittance";
        default:                              return "unknown";
    }
}

const char* colorModelName(lb::ColorModel m)
{
    switch (m) {
        case lb::MONOCHROMATIC_MODEL: return "monochrome";
        case lb::RGB_MODEL:           return "RGB";
        case lb::XYZ_MODEL:           return "CIE XYZ";
        case lb::SPECTRAL_MODEL:      return "spectral";
        default:                      return "unknown";
    }
}

const char* sourceTypeName(lb::SourceType s)
{
    switch (s) {
        case lb::MEASURED_SOURCE:  return "measured";
        case lb::EDITED_SOURCE:    return "edited";
        case lb::GENERATED_SOURCE: return "generated";
        default:                   return "unknown";
    }
}

// Most-derived parameterization first (DistortedSpherical and Specular are unrelated classes,
// but keep the order explicit anyway).
std::string coordinateSystemName(const lb::Brdf& brdf)
{
    if (dynamic_cast<const lb::SpecularCoordinatesBrdf*>(&brdf))
        return "specular coordinate system (inTheta, inPhi, specTheta, specPhi)";
    if (dynamic_cast<const lb::DistortedSphericalCoordinatesBrdf*>(&brdf))
        return "distorted spherical coordinate system";
    if (dynamic_cast<const lb::HalfDifferenceCoordinatesBrdf*>(&brdf))
        return "half-difference coordinate system";
    if (dynamic_cast<const lb::SphericalCoordinatesBrdf*>(&brdf))
        return "spherical coordinate system (inTheta, inPhi, outTheta, outPhi)";
    return "other (" + brdf.getAngle0Name() + ", ...)";
}

// ----------------------------------------------------------------------------- loading

struct Loaded {
    lb::FileType                  fileType = lb::UNKNOWN_FILE;
    lb::DataType                  dataType = lb::UNKNOWN_DATA;
    std::shared_ptr<lb::Brdf>     table;     // the BRDF table, or the BTDF's table (folded)
    std::shared_ptr<lb::Material> material;  // everything the file holds
};

// Uses libbsdf's own generic readers (lb::reader_utility), which pick the format by extension
// (.bsdf is told apart by content: Zemax / LightTools / RGL-EPFL).
bool load(const std::string& path, Loaded* l)
{
    {
        std::ifstream probe(path);
        if (!probe) {
            std::cerr << "error: cannot open " << path << "\n";
            return false;
        }
    }
    l->fileType = lb::reader_utility::classifyFile(path);
    switch (l->fileType) {
        case lb::SSDD_FILE:
        case lb::LIGHTTOOLS_FILE:
        case lb::INTEGRA_SDR_FILE:
        case lb::INTEGRA_SDT_FILE:
            l->material = lb::reader_utility::readMaterial(path, &l->fileType);
            break;
        case lb::UNKNOWN_FILE:
        case lb::GCMS4_FILE:
            std::cerr << "error: libbsdf does not recognise the format of " << path << "\n";
            return false;
        default: {
            l->table = lb::reader_utility::readBrdf(path, &l->fileType, &l->dataType);
            if (!l->table) break;
            // ASTM files do not say; lbconv defaults to BRDF as well.
            if (l->dataType == lb::UNKNOWN_DATA) l->dataType = lb::BRDF_DATA;
            std::shared_ptr<lb::Bsdf> bsdf;
            if (l->dataType == lb::BTDF_DATA)
                bsdf = std::make_shared<lb::Bsdf>(nullptr, std::make_shared<lb::Btdf>(l->table));
            else
                bsdf = std::make_shared<lb::Bsdf>(l->table, nullptr);
            l->material = std::make_shared<lb::Material>(bsdf);
            break;
        }
    }
    if (!l->material) {
        std::cerr << "error: libbsdf failed to read " << path << "\n";
        return false;
    }
    if (!l->table) {
        std::shared_ptr<lb::Bsdf> bsdf = l->material->getBsdf();
        if (bsdf && bsdf->getBrdf()) {
            l->table = bsdf->getBrdf();
            l->dataType = lb::BRDF_DATA;
        }
        else if (bsdf && bsdf->getBtdf()) {
            l->table = bsdf->getBtdf()->getBrdf();
            l->dataType = lb::BTDF_DATA;
        }
        else if (l->material->getSpecularReflectances()) {
            l->dataType = lb::SPECULAR_REFLECTANCE_DATA;
        }
        else if (l->material->getSpecularTransmittances()) {
            l->dataType = lb::SPECULAR_TRANSMITTANCE_DATA;
        }
    }
    return true;
}

// ----------------------------------------------------------------------------- eval

struct EvalOptions {
    bool clampAngles = false;
    bool nonneg      = false;
    bool srgb        = false;
    bool echo        = false;
    bool angles      = false;
    bool preferBtdf  = false;
};

std::vector<std::string> channelNames(const lb::SampleSet& ss, bool srgb)
{
    std::vector<std::string> names;
    int n = ss.getNumWavelengths();
    switch (ss.getColorModel()) {
        case lb::MONOCHROMATIC_MODEL: names = {"value"}; break;
        case lb::RGB_MODEL:           names = {"R", "G", "B"}; break;
        case lb::XYZ_MODEL:
            names = srgb ? std::vector<std::string>{"R_lin_sRGB", "G_lin_sRGB", "B_lin_sRGB"}
                         : std::vector<std::string>{"X", "Y", "Z"};
            break;
        default:
            for (int i = 0; i < n; ++i) names.push_back("nm" + num(ss.getWavelength(i)));
            break;
    }
    while (static_cast<int>(names.size()) < n) names.push_back("ch" + std::to_string(names.size()));
    names.resize(n);
    return names;
}

// Evaluates libbsdf at (inDir, outDir), both in libbsdf's upper-hemisphere convention.
lb::Spectrum evalTable(const lb::Brdf& brdf, const lb::Vec3& inDir, const lb::Vec3& outDir,
                       const EvalOptions& opt, double params[4])
{
    const lb::SampleSet* ss = brdf.getSampleSet();
    bool iso = ss->isIsotropic();
    // The same parameters libbsdf's getSpectrum computes (virtual fromXyz: includes the
    // specular offsets of SpecularCoordinatesBrdf / DistortedSphericalCoordinatesBrdf).
    params[1] = 0.0;
    if (iso) brdf.fromXyz(inDir, outDir, &params[0], &params[2], &params[3]);
    else     brdf.fromXyz(inDir, outDir, &params[0], &params[1], &params[2], &params[3]);

    if (!opt.clampAngles) {
        return brdf.getSpectrum(inDir, outDir);  // libbsdf's own evaluation, unchanged
    }
    const lb::Arrayd* axes[4] = {&ss->getAngles0(), &ss->getAngles1(), &ss->getAngles2(),
                                 &ss->getAngles3()};
    double a[4];
    for (int k = 0; k < 4; ++k) {
        const lb::Arrayd& ax = *axes[k];
        a[k] = std::min(std::max(params[k], ax[0]), ax[ax.size() - 1]);
    }
    if (iso) return lb::LinearInterpolator::getSpectrum(*ss, a[0], a[2], a[3]);
    return lb::LinearInterpolator::getSpectrum(*ss, a[0], a[1], a[2], a[3]);
}

bool parseNumbers(const std::string& line, double v[6])
{
    std::string s = line;
    for (char& c : s)
        if (c == ',' || c == ';' || c == '\t') c = ' ';
    std::istringstream in(s);
    for (int i = 0; i < 6; ++i) {
        std::string tok;
        if (!(in >> tok)) return false;
        char* end = nullptr;
        v[i] = std::strtod(tok.c_str(), &end);
        if (end == tok.c_str() || *end != '\0') return false;
    }
    return true;
}

// One parser for the subcommands' arguments: each known flag sets its bool, other words are
// positional; false (after printing the usage) on an unknown option or a wrong count.
bool parseArgs(const std::vector<std::string>& args,
               const std::vector<std::pair<const char*, bool*>>& flags,
               size_t positional, std::vector<std::string>* pos)
{
    for (const std::string& a : args) {
        auto f = std::find_if(flags.begin(), flags.end(),
                              [&](const std::pair<const char*, bool*>& x) { return a == x.first; });
        if (f != flags.end()) *f->second = true;
        else if (a.size() > 1 && a[0] == '-' && a[1] == '-') {
            std::cerr << "error: unknown option " << a << "\n" << kUsage;
            return false;
        }
        else pos->push_back(a);
    }
    if (pos->size() != positional) {
        std::cerr << kUsage;
        return false;
    }
    return true;
}

int cmdEval(const std::vector<std::string>& args)
{
    EvalOptions opt;
    std::vector<std::string> pos;
    if (!parseArgs(args,
                   {{"--clamp-angles", &opt.clampAngles}, {"--nonneg", &opt.nonneg},
                    {"--srgb", &opt.srgb}, {"--echo", &opt.echo}, {"--angles", &opt.angles},
                    {"--btdf", &opt.preferBtdf}},
                   2, &pos))
        return 2;
    Loaded l;
    if (!load(pos[0], &l)) return 1;
    if (opt.preferBtdf) {
        // A file with both (SSDD, LightTools) loads as its BRDF; --btdf selects the BTDF.
        std::shared_ptr<lb::Bsdf> bsdf = l.material->getBsdf();
        if (!bsdf || !bsdf->getBtdf()) {
            std::cerr << "error: " << pos[0] << " holds no BTDF\n";
            return 1;
        }
        l.table = bsdf->getBtdf()->getBrdf();
        l.dataType = lb::BTDF_DATA;
    }
    if (!l.table) {
        std::cerr << "error: " << pos[0] << " holds no BRDF/BTDF table (" << dataTypeName(l.dataType)
                  << ")\n";
        return 1;
    }
    const bool btdf = (l.dataType == lb::BTDF_DATA);
    const lb::SampleSet* ss = l.table->getSampleSet();
    const bool xyzToRgb = opt.srgb && ss->getColorModel() == lb::XYZ_MODEL;

    std::ifstream pairs(pos[1]);
    if (!pairs) {
        std::cerr << "error: cannot open " << pos[1] << "\n";
        return 1;
    }
    std::cerr << "libbsdf-tool eval: " << fileTypeName(l.fileType) << ", " << dataTypeName(l.dataType)
              << ", " << coordinateSystemName(*l.table) << ", "
              << colorModelName(ss->getColorModel()) << (xyzToRgb ? " -> linear sRGB" : "")
              << (btdf ? "; BTDF: wi.z > 0, wo.z < 0" : "; BRDF: wi.z > 0, wo.z > 0") << "\n";

    std::ostream& out = *g_out;
    std::vector<std::string> names = channelNames(*ss, opt.srgb);
    {
        std::string h;
        if (opt.echo) h = "wix,wiy,wiz,wox,woy,woz,";
        for (size_t i = 0; i < names.size(); ++i) h += (i ? "," : "") + names[i];
        if (opt.angles) {
            h += ",lb_angle0_deg,lb_angle1_deg,lb_angle2_deg,lb_angle3_deg";
        }
        out << h << "\n";
    }

    std::string line;
    long lineNo = 0, evaluated = 0;
    while (std::getline(pairs, line)) {
        ++lineNo;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.find_first_not_of(" \t") == std::string::npos) continue;
        double v[6];
        if (!parseNumbers(line, v)) {
            if (lineNo == 1 || line[0] == '#') continue;  // header or comment
            std::cerr << "error: " << pos[1] << ":" << lineNo << ": expected 6 numbers\n";
            return 1;
        }
        lb::Vec3 wi(v[0], v[1], v[2]);
        lb::Vec3 wo(v[3], v[4], v[5]);
        if (wi.norm() > 0) wi.normalize();
        if (wo.norm() > 0) wo.normalize();

        // gonio -> libbsdf (see the comment block at the top of this file).
        bool valid;
        lb::Vec3 inDir = wi, outDir = wo;
        if (btdf) {
            valid = wi.z() > 0 && wo.z() < 0;
            outDir.z() = -wo.z();  // what lb::Btdf::getSpectrum does (fold to |z|)
        }
        else {
            valid = wi.z() > 0 && wo.z() > 0;
        }

        lb::Spectrum sp = lb::Spectrum::Zero(ss->getNumWavelengths());
        double params[4] = {NAN, NAN, NAN, NAN};
        if (valid) {
            sp = evalTable(*l.table, inDir, outDir, opt, params);
            if (xyzToRgb) {
                lb::Vec3f rgb = lb::xyzToSrgb<lb::Vec3f>(lb::Vec3f(sp[0], sp[1], sp[2]));
                sp[0] = rgb[0];
                sp[1] = rgb[1];
                sp[2] = rgb[2];
            }
            if (opt.nonneg) sp = sp.cwiseMax(0.0f);
        }

        std::string s;
        if (opt.echo) {
            for (int i = 0; i < 6; ++i) s += num(v[i]) + ",";
        }
        for (int i = 0; i < sp.size(); ++i) s += (i ? "," : "") + num(sp[i]);
        if (opt.angles) {
            for (int k = 0; k < 4; ++k) s += "," + num(params[k] * 180.0 / M_PI);
        }
        out << s << "\n";
        ++evaluated;
    }
    std::cerr << "libbsdf-tool eval: " << evaluated << " pairs\n";
    return 0;
}

// ----------------------------------------------------------------------------- info

void printTableInfo(const lb::Brdf& brdf, std::ostream& out)
{
    const lb::SampleSet* ss = brdf.getSampleSet();
    out << "coordinate system: " << coordinateSystemName(brdf) << "\n";
    out << "isotropic (one angle1 knot): " << (ss->isIsotropic() ? "yes" : "no") << "\n";
    out << "source: " << sourceTypeName(brdf.getSourceType()) << "\n";
    lb::ReductionType rt = brdf.getReductionType();
    out << "reduction: "
        << (rt == lb::ReductionType::NONE ? "none" : std::to_string(static_cast<int>(rt)))
        << "\n";
    const lb::Arrayd* axes[4] = {&ss->getAngles0(), &ss->getAngles1(), &ss->getAngles2(),
                                 &ss->getAngles3()};
    const std::string names[4] = {brdf.getAngle0Name(), brdf.getAngle1Name(),
                                  brdf.getAngle2Name(), brdf.getAngle3Name()};
    const bool eq[4] = {ss->isEqualIntervalAngles0(), ss->isEqualIntervalAngles1(),
                        ss->isEqualIntervalAngles2(), ss->isEqualIntervalAngles3()};
    for (int k = 0; k < 4; ++k) {
        out << "angle" << k << " (" << names[k] << "): " << axes[k]->size() << " knots"
            << (eq[k] ? ", equal intervals from 0" : "") << "\n  " << degreeList(*axes[k])
            << "\n";
    }
    if (auto spec = dynamic_cast<const lb::SpecularCoordinatesBrdf*>(&brdf)) {
        if (spec->getNumSpecularOffsets() > 0)
            out << "specular offsets (deg, per inTheta knot): "
                << degreeList(spec->getSpecularOffsets()) << "\n";
        else
            out << "specular offsets: none\n";
    }
    int nwl = ss->getNumWavelengths();
    out << "color model: " << colorModelName(ss->getColorModel()) << ", " << nwl << " channel(s)\n";
    if (ss->getColorModel() == lb::SPECTRAL_MODEL) {
        out << "wavelengths (nm):";
        for (int i = 0; i < nwl; ++i) out << " " << ss->getWavelength(i);
        out << "\n";
    }
    // Value statistics over the stored samples.
    const lb::SpectrumList& spectra = ss->getSpectra();
    double mn = std::numeric_limits<double>::infinity(), mx = -mn;
    long neg = 0, total = 0, nonfinite = 0;
    for (const lb::Spectrum& sp : spectra) {
        for (int i = 0; i < sp.size(); ++i) {
            ++total;
            if (!std::isfinite(sp[i])) {
                ++nonfinite;
                continue;
            }
            mn = std::min(mn, static_cast<double>(sp[i]));
            mx = std::max(mx, static_cast<double>(sp[i]));
            if (sp[i] < 0) ++neg;
        }
    }
    out << "samples: " << spectra.size() << " directions x " << nwl << " = " << total
        << " values; min " << num(mn) << ", max " << num(mx) << " (1/sr); negative " << neg
        << "; non-finite " << nonfinite << "\n";
}

void printSpecular(const char* what, const lb::SampleSet2D& ss2, std::ostream& out)
{
    out << what << ": " << ss2.getNumTheta() << " theta x " << ss2.getNumPhi() << " phi, "
        << colorModelName(ss2.getColorModel()) << ", " << ss2.getNumWavelengths() << " channel(s)\n"
        << "  theta: " << degreeList(ss2.getThetaArray()) << "\n"
        << "  phi: " << degreeList(ss2.getPhiArray()) << "\n";
}

int cmdInfo(const std::vector<std::string>& args)
{
    if (args.size() != 1) {
        std::cerr << kUsage;
        return 2;
    }
    Loaded l;
    if (!load(args[0], &l)) return 1;
    std::ostream& out = *g_out;
    out << "file: " << args[0] << "\n";
    out << "format (libbsdf classifyFile): " << fileTypeName(l.fileType) << "\n";
    std::shared_ptr<lb::Bsdf> bsdf = l.material->getBsdf();
    bool any = false;
    if (bsdf && bsdf->getBrdf()) {
        out << "[BRDF]\n";
        printTableInfo(*bsdf->getBrdf(), out);
        any = true;
    }
    if (bsdf && bsdf->getBtdf()) {
        out << "[BTDF] (libbsdf evaluates it with outDir folded to |z|)\n";
        printTableInfo(*bsdf->getBtdf()->getBrdf(), out);
        any = true;
    }
    if (auto r = l.material->getSpecularReflectances()) {
        printSpecular("[specular reflectance]", *r, out);
        any = true;
    }
    if (auto t = l.material->getSpecularTransmittances()) {
        printSpecular("[specular transmittance]", *t, out);
        any = true;
    }
    if (!any) out << "(no data)\n";
    return 0;
}

// ----------------------------------------------------------------------------- specular

int cmdSpecular(const std::vector<std::string>& args)
{
    if (args.size() < 2) {
        std::cerr << kUsage;
        return 2;
    }
    Loaded l;
    if (!load(args[0], &l)) return 1;
    std::ostream& out = *g_out;
    out << "kind,sigma_deg,values\n";
    bool any = false;
    for (auto [kind, ss] : {std::pair{"reflectance", l.material->getSpecularReflectances()},
                            std::pair{"transmittance", l.material->getSpecularTransmittances()}}) {
        if (!ss) continue;
        any = true;
        for (size_t i = 1; i < args.size(); ++i) {
            double deg = std::strtod(args[i].c_str(), nullptr);
            lb::Spectrum sp = ss->getSpectrum(deg * M_PI / 180.0);
            out << kind << "," << num(deg);
            for (int k = 0; k < sp.size(); ++k) out << "," << num(sp[k]);
            out << "\n";
        }
    }
    if (!any) {
        std::cerr << "error: " << args[0] << " holds no specular reflectance or transmittance\n";
        return 1;
    }
    return 0;
}

// ----------------------------------------------------------------------------- convert

int cmdConvert(const std::vector<std::string>& args)
{
    bool arrange = false, binary = false;
    std::vector<std::string> pos;
    if (!parseArgs(args, {{"--arrange", &arrange}, {"--binary", &binary}}, 2, &pos)) return 2;
    const std::string& inPath = pos[0];
    const std::string& outPath = pos[1];
    if (endsWith(outPath, ".bsdf")) {
        std::cerr << "error: libbsdf has no writer for .bsdf (Zemax/LightTools/RGL); it writes "
                     ".ddr/.ddt and .ssdd only\n";
        return 1;
    }
    bool toDdr = endsWith(outPath, ".ddr"), toDdt = endsWith(outPath, ".ddt");
    bool toSsdd = endsWith(outPath, ".ssdd");
    bool toSdr = endsWith(outPath, ".sdr"), toSdt = endsWith(outPath, ".sdt");
    if (!toDdr && !toDdt && !toSsdd && !toSdr && !toSdt) {
        std::cerr << "error: output extension must be .ddr, .ddt, .ssdd, .sdr or .sdt\n";
        return 1;
    }

    Loaded l;
    if (!load(inPath, &l)) return 1;
    std::string comments = std::string("Converted by gonio's libbsdf-tool (libbsdf ") + lb::getVersion() +
                           ") from " + inPath;

    if (toSdr || toSdt) {
        auto ss = toSdr ? l.material->getSpecularReflectances()
                        : l.material->getSpecularTransmittances();
        if (!ss) {
            std::cerr << "error: " << inPath << " holds no specular "
                      << (toSdr ? "reflectance" : "transmittance") << "\n";
            return 1;
        }
        if (!lb::SdrWriter::write(outPath, *ss, comments)) {
            std::cerr << "error: lb::SdrWriter failed for " << outPath << "\n";
            return 1;
        }
        std::cerr << "wrote " << outPath << " (SDR writer)\n";
        return 0;
    }

    if (toSsdd) {
        // Everything the input holds (BRDF/BTDF/specular parts), values as stored: 1/sr,
        // angles in degrees, plane-symmetric inputs already mirrored to 0..360 by the reader.
        // lb::SsddWriter::write(Material) dereferences material.getBsdf() unconditionally, so a
        // specular-only input (SDR/SDT) would crash it: give it an empty Bsdf instead.
        std::shared_ptr<lb::Material> material = l.material;
        if (!material->getBsdf()) {
            material = std::make_shared<lb::Material>(std::make_shared<lb::Bsdf>(nullptr, nullptr),
                                                      l.material->getSpecularReflectances(),
                                                      l.material->getSpecularTransmittances());
        }
        bool ok = lb::SsddWriter::write(outPath, *material,
                                        binary ? lb::SsddWriter::DataFormat::BINARY_DATA
                                               : lb::SsddWriter::DataFormat::ASCII_DATA,
                                        comments);
        if (!ok) {
            std::cerr << "error: lb::SsddWriter failed for " << outPath << "\n";
            return 1;
        }
        std::cerr << "wrote " << outPath << " (SSDD)\n";
        return 0;
    }

    // DDR/DDT: pick the table matching the extension when the input has both.
    std::shared_ptr<lb::Brdf> table;
    lb::DataType dataType = lb::UNKNOWN_DATA;
    std::shared_ptr<lb::Bsdf> bsdf = l.material->getBsdf();
    if (bsdf) {
        if (toDdr && bsdf->getBrdf()) { table = bsdf->getBrdf(); dataType = lb::BRDF_DATA; }
        else if (toDdt && bsdf->getBtdf()) { table = bsdf->getBtdf()->getBrdf(); dataType = lb::BTDF_DATA; }
        else if (bsdf->getBrdf()) { table = bsdf->getBrdf(); dataType = lb::BRDF_DATA; }
        else if (bsdf->getBtdf()) { table = bsdf->getBtdf()->getBrdf(); dataType = lb::BTDF_DATA; }
    }
    if (!table) {
        std::cerr << "error: " << inPath << " holds no BRDF/BTDF table\n";
        return 1;
    }
    if ((dataType == lb::BRDF_DATA && toDdt) || (dataType == lb::BTDF_DATA && toDdr)) {
        std::cerr << "warning: writing " << dataTypeName(dataType) << " data to " << outPath
                  << "; DDR and DDT files differ only by extension\n";
    }
    // lb::DdrWriter::convert copies a specular-coordinate table unchanged and resamples any
    // other parameterization onto a specular grid (19 x 1|37 x 91 x 73 knots, or at least
    // 181 x 73 outgoing knots for spherical tables).
    std::unique_ptr<lb::SpecularCoordinatesBrdf> spec(lb::DdrWriter::convert(*table));
    if (arrange) spec.reset(lb::DdrWriter::arrange(*spec, dataType));
    if (!lb::DdrWriter::write(outPath, *spec, comments)) {
        std::cerr << "error: lb::DdrWriter failed for " << outPath << "\n";
        return 1;
    }
    std::cerr << "wrote " << outPath << " (DDR writer" << (arrange ? ", arranged" : "") << ")\n";
    return 0;
}

} // namespace

int main(int argc, char** argv)
{
    // libbsdf's readers call std::ios_base::sync_with_stdio(false); with libstdc++ the first
    // such call replaces (and destroys) the buffers of std::cout/std::cerr. Make that first call
    // here, before keeping a pointer to stdout's buffer; later calls are then no-ops.
    std::ios_base::sync_with_stdio(false);
    std::ostream realStdout(std::cout.rdbuf());
    realStdout.precision(9);
    g_out = &realStdout;
    std::cout.rdbuf(std::cerr.rdbuf());  // libbsdf's lbInfo/lbWarn/lbError go to stderr
    lb::Log::setNotificationLevel(lb::Log::Level::WARN_MSG);

    std::vector<std::string> args(argv + 1, argv + argc);
    while (!args.empty() && (args[0] == "-v" || args[0] == "-q")) {
        lb::Log::setNotificationLevel(args[0] == "-v" ? lb::Log::Level::INFO_MSG
                                                      : lb::Log::Level::OFF_MSG);
        args.erase(args.begin());
    }
    if (args.empty() || args[0] == "-h" || args[0] == "--help") {
        std::cerr << kUsage;
        return args.empty() ? 2 : 0;
    }
    std::string cmd = args[0];
    args.erase(args.begin());
    int rc;
    if (cmd == "eval") rc = cmdEval(args);
    else if (cmd == "convert") rc = cmdConvert(args);
    else if (cmd == "info") rc = cmdInfo(args);
    else if (cmd == "specular") rc = cmdSpecular(args);
    else {
        std::cerr << "error: unknown command " << cmd << "\n" << kUsage;
        rc = 2;
    }
    realStdout.flush();
    return rc;
}
