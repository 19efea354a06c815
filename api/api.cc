// Anchor translation unit so that the api library always has a source.
namespace dismantle::api_anchor {}
